"""Figures of a sweep: error against wall time, error against resolution, time per step against N."""
import math
import os

import numpy as np


def fit_power(x, y):
    """Exponent and prefactor of y = c x^k by least squares in log-log; (nan, nan) for < 2 points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return float("nan"), float("nan")
    k, c = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return float(k), float(math.exp(c))


def _f(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def _by_scheme(rows):
    out = {}
    for r in rows:
        if r.get("status") == "ok":
            out.setdefault(r["scheme"], []).append(r)
    return out


def _log_ticks(ax):
    """Labelled ticks at 1, 2, 5 x 10^k inside each log axis's view (at most 6, thinned; the minor ticks unlabelled):
    matplotlib labels a log axis spanning less than a decade at its minor ticks, which overprinted (issue 31,
    item 8)."""
    import math
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter
    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() != "log":
            continue
        lo, hi = sorted(axis.get_view_interval())
        if not (lo > 0 and math.isfinite(hi)):
            continue
        vals = [m * 10.0 ** k for k in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
                for m in (1, 2, 5) if lo <= m * 10.0 ** k <= hi]
        while len(vals) > 6:
            vals = vals[::2]
        if len(vals) < 2:
            vals = [lo, hi]
        axis.set_major_locator(FixedLocator(vals))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.2g}"))
        axis.set_minor_formatter(NullFormatter())


def draw_all(out, rows, case):
    """pareto.png, convergence.png, cost.png into ``out``; returns the fitted exponents."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fits = {}
    groups = _by_scheme(rows)
    name = next((r["headline_error"] for r in rows if r.get("headline_error")), "error")
    fig, ax = plt.subplots(figsize=(5, 4))
    for s, rs in groups.items():
        w, e = [_f(r.get("run_time_s", r["wall_time_s"])) for r in rs], [_f(r["headline_value"]) for r in rs]
        ax.loglog(w, e, "o-", label=s)
        for r, wi, ei in zip(rs, w, e):
            ax.annotate(f"N={r['resolution']}", (wi, ei), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set(xlabel="run time (s), numba's compilation and cache loads left out", ylabel=name,
           title=f"{case}: error against run time")
    ax.legend(), ax.grid(alpha=0.3, which="both"), _log_ticks(ax)
    fig.tight_layout(), fig.savefig(os.path.join(out, "pareto.png"), dpi=120), plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 4))
    for s, rs in groups.items():
        n, e = [_f(r["resolution"]) for r in rs], [_f(r["headline_value"]) for r in rs]
        k, _ = fit_power(n, e)
        fits[f"order_{s}"] = -k
        ax.loglog(n, e, "o-", label=f"{s}: order {-k:.2f}")
    ax.set(xlabel="resolution N", ylabel=name, title=f"{case}: convergence")
    ax.legend(), ax.grid(alpha=0.3, which="both"), _log_ticks(ax)
    fig.tight_layout(), fig.savefig(os.path.join(out, "convergence.png"), dpi=120), plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 4))
    for s, rs in groups.items():
        n = [_f(r["n_fluid"]) for r in rs]
        t = [_f(r.get("run_time_s", r["wall_time_s"])) / max(_f(r["n_steps"]), 1.0) for r in rs]
        k, _ = fit_power(n, t)
        fits[f"step_time_exponent_{s}"] = k
        ax.loglog(n, t, "o-", label=f"{s}: N^{k:.2f}")
    ax.set(xlabel="fluid particles", ylabel="run time per step (s), JIT left out", title=f"{case}: cost per step")
    ax.legend(), ax.grid(alpha=0.3, which="both"), _log_ticks(ax)
    fig.tight_layout(), fig.savefig(os.path.join(out, "cost.png"), dpi=120), plt.close(fig)
    return fits


def draw_stability(path, res):
    """stability.png: each search of a stability map (consph.run.stability) as its trials in run order, the
    parameter on a log axis, stable runs filled and failed ones crossed with their check, and the stable and
    failing ends of the bracket marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k in ("cfl", "c0_factor") if k in res]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys), 3.6), squeeze=False, constrained_layout=True)
    for ax, key in zip(axes[0], keys):
        r = res[key]
        for i, tr in enumerate(r["trials"]):
            ok = tr["status"] == "ok"
            ax.plot(tr["value"], i + 1, "o" if ok else "x", color="C2" if ok else "C3", ms=7,
                    label=None if i else "stable (o) / failed (x)")
            if not ok:
                ax.annotate(tr["check"], (tr["value"], i + 1), fontsize=7, xytext=(4, -3), textcoords="offset points")
        for v, style, name in ((r["stable"], "C2", "stable end"), (r["failing"], "C3", "failing end")):
            if v is not None:
                ax.axvline(v, color=style, ls="--", lw=0.8, label=f"{name} {v:.3g}")
        ax.set_xscale("log")
        ax.set_xlim(r["range"][0] / 1.3, r["range"][1] * 1.3)
        ax.set_ylim(0.3, len(r["trials"]) + 0.7)
        ax.set_yticks(range(1, len(r["trials"]) + 1))
        ax.set(xlabel=key, ylabel="trial (run order)",
               title=f"{res['case']} {res['scheme']} N={res['resolution']}: {key} ({r['direction']})")
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3, which="both")
        _log_ticks(ax)
    fig.savefig(path, dpi=120)
    plt.close(fig)
