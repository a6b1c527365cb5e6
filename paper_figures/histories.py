"""Dam-break histories against experiment: surge front Z(T) and downstream-wall pressure P(T) at 0.2H.

Data: Koshizuka & Oka (1996); Martin & Moyce (1952), Fig. 3 (n^2 = 2); Buchner (2002);
all as digitized by PySPH (line 1 of each file in consph/cases/data).
"""
from . import style
from .data import Missing, reference, sweep, timeseries

NAME = "dambreak_histories"
FRONT_DATA = (("koshizuka_oka_1996_experiment_front", "Koshizuka & Oka 1996", "x"),
              ("martin_moyce_1952_n2_2_a2.25in", "Martin & Moyce 1952, a = 2.25 in", "+"),
              ("martin_moyce_1952_n2_2_a1.125in", "Martin & Moyce 1952, a = 1.125 in", "1"))


def _runs(results, case):
    """(scheme, N) of the finished runs: every scheme at its two finest resolutions."""
    rows = sweep(results, case)
    out = []
    for s in dict.fromkeys(r["scheme"] for r in rows):
        ns = sorted(int(r["resolution"]) for r in rows if r["scheme"] == s)
        out += [(s, n) for n in ns[-2:]]
    return out


def _plot_runs(ax, results, case, key, scale=1.0):
    for s, n in _runs(results, case):
        st = style.scheme(s)
        try:
            ts = timeseries(results, case, s, n)
        except Missing:
            continue
        ax.plot(ts["T"], ts[key] / scale, color=st["color"], lw=0.9,
                ls="-" if n == max(m for t, m in _runs(results, case) if t == s) else ":",
                label=f"{st['label']}, N = {n}")


def draw(results, out):
    fig, axes = style.figure(ncols=2)
    drawn = 0
    ax = axes[0, 0]
    try:
        _plot_runs(ax, results, "dam-break", "Z")
        for name, lab, mk in FRONT_DATA:
            _, T, Z = reference(name)
            ax.plot(T, Z, marker=mk, color="k", ls="none", ms=4, label=lab)
        ax.set(xlabel="T = t sqrt(2g/a)", ylabel="Z = x_front / a", title="dam-break: surge front", xlim=(0, 3.5),
               ylim=(0.8, 4.5))
        ax.legend()
        drawn += 1
    except Missing:
        ax.set_visible(False)
    ax = axes[0, 1]
    try:
        _plot_runs(ax, results, "dam-break-impact", "p_0.2", scale=1000.0 * 9.81 * 0.3)
        _, T, P = reference("buchner_2002_2d_dambreak_wall_pressure")
        ax.plot(T, P, **style.DATA, ms=3, label="Buchner 2002")
        ax.set(xlabel="T = t sqrt(g/H)", ylabel="P = p / (rho g H) at y = 0.2H", title="dam-break-impact: wall pressure",
               xlim=(0, 7.5), ylim=(-0.5, 3.0))
        ax.legend()
        drawn += 1
    except Missing:
        ax.set_visible(False)
    if not drawn:
        raise Missing("no dam-break or dam-break-impact sweep")
    return style.save(fig, out, NAME)
