"""Stability maps of the dam break and the Taylor-Green vortex, both schemes (issue 6, item 2).

    NUMBA_NUM_THREADS=1 python validation/stability.py [--cases dam-break,taylor-green]
                                                       [--resolutions 20] [--runs 7] [--out DIR]

For each case and scheme, consph.run.stability bisects the largest stable cfl in [0.05, 1] and,
for WCSPH, the smallest stable c0_factor in [1, the case default] at the default cfl, each
with 7 runs to the case's default t_end (dam break: T = t sqrt(2 g / a) = 3.5, the collapse,
the surge along the floor and the run-up at the downstream wall from T ~ 2.6; Taylor-Green:
t = 2 U / L, the case's own).  Writes validation/results/stability/: table.md (the table and
the dam-break step ratio), stability.json (every trial), stability.png (the trials against
the searched value) and the trial runs under CASE-SCHEME/trials/.

Row spacing: the trials set output_dT = 0.5 (dam break) and output_dt = 0.5 s (Taylor-Green), see
OVERRIDES.  Step comparison: mean step dt_mean = t_end / n_steps in the WCSPH acoustic unit
tau = h / (c0 + u_ref), c0 = c0_factor u_ref at the case default (consph.run.stability).
"""
import argparse
import json
import os
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from consph.cases import CASES
from consph.run.stability import markdown, stability

HERE = os.path.dirname(os.path.abspath(__file__))
SCHEMES = ("wcsph", "constrained")
# the trials write history rows only every 0.5 (T, resp. s): run_case lands a step on every row time, which with
# the cases' own spacings (dam break 0.05 T = 0.0043 s, Taylor-Green 0.1 s) would cap the constrained scheme's
# step (measured: its dt_max at cfl = 1 was exactly 0.0043 s on the dam break and 0.1 s on Taylor-Green at N = 20)
OVERRIDES = {"dam-break": {"output_dT": 0.5}, "taylor-green": {"output_dt": 0.5}}
COLOURS = {"nan": "tab:red", "escaped": "tab:orange", "penetration": "tab:purple", "density": "tab:red",
           "constraint solve": "tab:brown"}


def ratio_line(results, case="dam-break", resolution=20):
    """The constrained scheme's largest stable mean step over WCSPH's, on ``case`` at ``resolution``."""
    r = {x["scheme"]: x for x in results if x["case"] == case and x["resolution"] == resolution}
    if not all(s in r for s in SCHEMES) or any(r[s]["cfl"]["stable_trial"] is None for s in SCHEMES):
        return None, ""
    c, w = r["constrained"]["cfl"], r["wcsph"]["cfl"]
    ratio = c["stable_trial"]["dt_mean"] / w["stable_trial"]["dt_mean"]
    bound = " (a lower bound: the constrained scheme is stable at cfl = 1, the top of the admitted range)" \
        if c["bound_only"] else ""
    return ratio, (f"{case}, N = {r['wcsph']['resolution']}: largest stable mean step, constrained "
                   f"{c['stable_trial']['dt_mean']:.3g} s (cfl {c['stable']:.3g}, C_ac = {c['stable_trial']['C_ac']:.3g}) "
                   f"against WCSPH {w['stable_trial']['dt_mean']:.3g} s (cfl {w['stable']:.3g}, C_ac = "
                   f"{w['stable_trial']['C_ac']:.3g}): ratio {ratio:.3g}{bound}.")


def figure(results, path):
    cases = list(dict.fromkeys((r["case"], r["resolution"]) for r in results))
    fig, axes = plt.subplots(2, len(cases), figsize=(5.5 * len(cases), 6.5), squeeze=False)
    for j, (case, res) in enumerate(cases):
        for i, key in enumerate(("cfl", "c0_factor")):
            ax = axes[i, j]
            rows = [(r["scheme"], r[key]) for r in results if (r["case"], r["resolution"]) == (case, res) and key in r]
            for y, (scheme, s) in enumerate(rows):
                for t in s["trials"]:
                    if t["status"] == "ok":
                        ax.plot(t["value"], y, "o", color="tab:green", ms=7)
                    else:
                        ax.plot(t["value"], y, "x", color=COLOURS.get(t["check"], "k"), ms=9, mew=2)
                        ax.annotate(t["check"], (t["value"], y), textcoords="offset points", xytext=(0, 8),
                                    ha="center", fontsize=7, rotation=30)
                if s["bound_only"]:
                    ax.annotate("stable at the top of the range", (s["stable"], y), textcoords="offset points",
                                xytext=(-6, -14), ha="right", fontsize=7)
                if s["stable"] is not None:
                    ax.axvline(s["stable"], ymin=(y + 0.1) / len(rows), ymax=(y + 0.9) / len(rows), color="tab:green",
                               lw=1, ls="--")
            ax.set_xscale("log")
            ax.set_yticks(range(len(rows)), [r[0] for r in rows])
            ax.set_ylim(-0.6, len(rows) - 0.4)
            ax.set_xlabel(key + ("  (WCSPH, at the default cfl)" if key == "c0_factor" else ""))
            ax.set_title(f"{case}, N = {res}" if i == 0 else "")
            ax.grid(True, which="both", alpha=0.3)
            if not rows:
                ax.set_visible(False)
    fig.suptitle("stability maps: o stable to t_end, x first failed check (dashed: the largest stable cfl, "
                 "smallest stable c0_factor)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="dam-break,taylor-green")
    ap.add_argument("--resolutions", default="20", help="comma-separated")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "stability"))
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    results, skipped, times = [], [], {}
    for case in a.cases.split(","):
        if case not in CASES:
            skipped.append(case)
            continue
        for n in (int(v) for v in a.resolutions.split(",")):
            for scheme in SCHEMES:
                t0 = time.perf_counter()
                results.append(stability(case, scheme, resolution=n, runs=a.runs, overrides=OVERRIDES.get(case),
                                         out=os.path.join(a.out, f"{case}-{scheme}-N{n}"), log=print))
                times[f"{case} {scheme} N={n}"] = time.perf_counter() - t0
    lines = {n: ratio_line(results, resolution=n) for n in dict.fromkeys(r["resolution"] for r in results)}
    ratio = {n: v[0] for n, v in lines.items() if v[0] is not None}
    line = "\n\n".join(v[1] for v in lines.values() if v[1])
    with open(os.path.join(a.out, "stability.json"), "w") as f:
        json.dump({"results": results, "dam_break_step_ratio": ratio, "wall_s": times, "skipped": skipped}, f, indent=1)
    figure(results, os.path.join(a.out, "stability.png"))
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write("# Stability maps\n\n" + markdown(results) + "\n")
        f.write("Stable: the run reaches t_end without a failed check (consph.schemes.diagnostics; density bound = the "
                "case's rho_err_bound). C_ac = dt_mean (c0 + u_ref) / h with the case's default c0_factor; "
                "dt_mean = t_end / n_steps of the largest stable trial.\n\n")
        if line:
            f.write(line + "\n\n")
        f.write("Wall time per map (s, 1 numba thread, a shared 2-core machine): "
                + ", ".join(f"{k} {v:.0f}" for k, v in times.items()) + ".\n")
        if skipped:
            f.write(f"\nNot run (case not registered): {', '.join(skipped)}.\n")
    print(markdown(results))
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
