"""Poiseuille and Couette velocity profiles against the exact solutions at t = 0.02, 0.1, 1 s.

Exact solutions: Morris, Fox & Zhu (1997), Eqs. 21-22, from ``consph.analysis.analytic``.  Markers:
v_x averaged over each lattice row of the chosen resolution (both schemes).
"""
import numpy as np

from consph.analysis import analytic
from consph.cases.channel import ChannelParams, L

from . import style
from .data import Missing, profiles

NAME = "channel_profiles"
RESOLUTION = 20


def _rows(y, vx, n):
    k = np.round(y / (L / n) - 0.5).astype(int)
    ks = np.unique(k)
    return np.array([y[k == i].mean() for i in ks]), np.array([vx[k == i].mean() for i in ks])


def draw(results, out):
    p = ChannelParams()
    fig, axes = style.figure(ncols=2)
    drawn = 0
    for ax, case in zip(axes[0], ("poiseuille", "couette")):
        try:
            prof = profiles(results, case)
        except Missing:
            ax.set_visible(False)
            continue
        ns = sorted({k[1] for k in prof})
        n = RESOLUTION if RESOLUTION in ns else ns[len(ns) // 2]
        yy = np.linspace(0.0, L, 200)
        times = sorted({k[2] for k in prof})
        for t in times:
            ve = analytic.couette(yy, t, p.V0, L, p.nu) if case == "couette" else analytic.poiseuille(yy, t, p.F, L, p.nu)
            ax.plot(1e3 * yy, 1e6 * ve, "k-", lw=0.8)
            ax.annotate(f"t = {t:g} s", (1e3 * yy[100], 1e6 * ve[100]), fontsize=6, xytext=(2, 2),
                        textcoords="offset points")
            for s in ("wcsph", "constrained"):
                if (s, n, t) not in prof:
                    continue
                st = style.scheme(s)
                y, v = _rows(*prof[(s, n, t)], n)
                ax.plot(1e3 * y, 1e6 * v, linestyle="none", marker=st["marker"], color=st["color"],
                        mfc="none" if s == "constrained" else st["color"], ms=3,
                        label=st["label"] if t == times[-1] else None)
        ax.set(xlabel="y (mm)", ylabel="v_x (um/s)", title=f"{case}, N = {n} (lines: exact)")
        ax.legend(loc="upper left")
        drawn += 1
    if not drawn:
        raise Missing("no profiles.csv for poiseuille or couette")
    return style.save(fig, out, NAME)
