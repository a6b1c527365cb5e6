"""Dam breaks with both schemes against experiments: front and wall-pressure errors, wall time.

    python validation/dambreak.py [--cases dam-break,dam-break-impact] [--schemes wcsph,constrained]
                                  [--resolutions 40,80] [--set key=value ...]

Writes validation/results/<case>/<scheme>_N<res>/ (outputs, histories.png, snapshots.png)
and validation/results/<case>/table.md.
"""
import argparse
import os
import sys

from consph.cli import parse_sets
from consph.simulate import run_case

HERE = os.path.dirname(os.path.abspath(__file__))
KEYS = {"dam-break": ["front_rms_rel_koshizuka_oka_1996_experiment_front",
                      "front_rms_rel_martin_moyce_1952_n2_2_a2.25in",
                      "front_best_shift_T_koshizuka_oka_1996_experiment_front",
                      "front_best_shift_T_martin_moyce_1952_n2_2_a2.25in"],
        "dam-break-impact": ["p_0.2_peak_T", "p_0.2_peak_P", "p_0.2_peak_T_rel_buchner_2002_2d_dambreak_wall_pressure",
                             "p_0.2_peak_P_rel_buchner_2002_2d_dambreak_wall_pressure",
                             "p_0.2_rms_buchner_2002_2d_dambreak_wall_pressure"]}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="dam-break,dam-break-impact")
    ap.add_argument("--schemes", default="wcsph,constrained")
    ap.add_argument("--resolutions", default="40,80")
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args(argv)
    for case in a.cases.split(","):
        lines = [f"# {case}", "", "| scheme | N | steps | dt min / max (s) | wall (s) | "
                 + " | ".join(KEYS[case]) + " |", "|---|---|---|---|---|" + "---|" * len(KEYS[case])]
        for scheme in a.schemes.split(","):
            for n in (int(r) for r in a.resolutions.split(",")):
                out = os.path.join(HERE, "results", case, f"{scheme}_N{n}")
                m = run_case(case, scheme=scheme, resolution=n, out=out, overrides=parse_sets(a.set), quiet=True)
                e = m["errors"]
                lines.append(f"| {scheme} | {n} | {m['n_steps']} | {m['dt']['min']:.2e} / {m['dt']['max']:.2e} | "
                             f"{m['wall_time_s']:.1f} | " + " | ".join(f"{e.get(k, float('nan')):.4g}" for k in KEYS[case])
                             + " |")
                print(lines[-1], flush=True)
        os.makedirs(os.path.join(HERE, "results", case), exist_ok=True)
        with open(os.path.join(HERE, "results", case, "table.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
