"""Poiseuille and Couette against Morris et al. (1997): errors, observed order, wall time.

    python validation/channels.py [--cases poiseuille,couette] [--schemes wcsph]
                                  [--resolutions 10,20,40,80] [--t-end 1.0] [--set key=value ...]

Writes validation/results/<case>/<scheme>_N<res>/ (each run's outputs) and
validation/results/<case>/table.md with the relative L2 error of v_x at each
output time and the observed order between successive resolutions.
"""
import argparse
import math
import os
import sys

from consph.cli import parse_sets
from consph.simulate import run_case

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="poiseuille,couette")
    ap.add_argument("--schemes", default="wcsph")
    ap.add_argument("--resolutions", default="10,20,40,80")
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args(argv)
    res = [int(r) for r in a.resolutions.split(",")]
    for case in a.cases.split(","):
        rows = []
        for scheme in a.schemes.split(","):
            prev = None
            for n in res:
                out = os.path.join(HERE, "results", case, f"{scheme}_N{n}")
                m = run_case(case, scheme=scheme, resolution=n, t_end=a.t_end, out=out,
                             overrides=parse_sets(a.set), quiet=True)
                errs = {k: v for k, v in m["errors"].items() if k.startswith("L2_vx_rel")}
                order = {k: math.log2(prev[k] / v) if prev and prev.get(k) and v > 0 else float("nan")
                         for k, v in errs.items()}
                rows.append((scheme, n, m["n_steps"], m["wall_time_s"], errs, order))
                prev = errs
                print(case, scheme, n, m["n_steps"], f"{m['wall_time_s']:.1f}s",
                      " ".join(f"{k}={v:.3e}" for k, v in errs.items()), flush=True)
        keys = sorted({k for r in rows for k in r[4]}, key=lambda k: float(k.split("_t")[-1]))
        lines = [f"# {case}: relative L2 error of v_x (observed order in brackets)", "",
                 "| scheme | N | steps | wall (s) | " + " | ".join(keys) + " |",
                 "|---|---|---|---|" + "---|" * len(keys)]
        for scheme, n, steps, wall, errs, order in rows:
            cells = [f"{errs[k]:.3e} ({order[k]:.2f})" if k in errs else "" for k in keys]
            lines.append(f"| {scheme} | {n} | {steps} | {wall:.1f} | " + " | ".join(cells) + " |")
        os.makedirs(os.path.join(HERE, "results", case), exist_ok=True)
        with open(os.path.join(HERE, "results", case, "table.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
        print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
