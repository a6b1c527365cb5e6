"""The constrained formulations side by side with WCSPH (issue 15): one harness, whole runs.

For each case and resolution the variants run one after another in this process, ``--repeats``
rounds, alternating (WCSPH, then each formulation of the constrained scheme), each a whole
``consph run`` (scene, compile-warm scheme construction, stepping, outputs) into
``--out/<case>_<N>/<variant>_<round>``.  Printed per variant: the median wall time and its ratio
to WCSPH's in the same rounds, steps, solver iterations per step, and the case's errors:

- ``dam-break``: the surge front's RMS error against Koshizuka & Oka (1996) (relative to a) and
  against a converged reference run (``--reference``), the pressure noise at T = 1, 2, 3
  (consph.analysis.pressure_filter.pressure_noise: RMS of p minus its linear-MLS fit over the fluid
  deeper than 3h, over rho0 g H);
- ``hydrostatic``: the raw row-averaged and per-particle RMS pressure errors below 3h at t_end;
- any other case: its headline error.

    consph run dam-break --scheme wcsph --resolution 160 --out results/ref160      # the reference, ~6 min
    python validation/formulations.py --case dam-break --resolutions 40,80 --reference results/ref160
    python validation/formulations.py --case hydrostatic --resolutions 20 --variants wcsph,projection,spook
"""
import argparse
import csv
import json
import os
import statistics

import numpy as np

from consph.cases.references import compare_front
from consph.run.simulate import run_case

VARIANTS = {
    "wcsph": ("wcsph", {}),
    "projection": ("constrained", {"formulation": "projection"}),
    "spook": ("constrained", {"formulation": "spook"}),
    "spook-wall-rows": ("constrained", {"formulation": "spook", "spook_walls": "constraints"}),
    "df": ("constrained", {"formulation": "df"}),
    "df_trapezoidal": ("constrained", {"formulation": "df_trapezoidal"}),
    "df_lps": ("constrained", {"formulation": "df_lps"}),
}


def measures(case, m):
    e = m.get("errors", {})
    if case.startswith("dam-break"):
        keys = [k for k in e if k.startswith("front_rms_rel_koshizuka") or k.startswith("p_noise_rms")]
    elif case != "hydrostatic":
        keys = [m["headline_error"]] if m.get("headline_error") in e else []
    else:
        last = max((float(k.rsplit("_t", 1)[1]) for k in e if k.startswith("p_err_rms_below3h_t")), default=None)
        keys = [k for k in e if last is not None and k.endswith(f"_t{last:g}") and
                k.startswith(("p_err_rowavg_max_below3h", "p_err_rms_below3h", "Ek_over_Ep"))]
    return {k: e[k] for k in sorted(keys)}


def front_against(run_dir, ref_dir, T_max=3.0):
    """(RMS, max) relative error of the surge front Z(T) of the run in ``run_dir`` against the run in ``ref_dir``
    (a converged reference, e.g. N = 160), over T <= T_max (consph.cases.references.compare_front)."""
    def rows(d):
        with open(os.path.join(d, "timeseries.csv")) as fh:
            return [{"T": float(r["T"]), "Z": float(r["Z"])} for r in csv.DictReader(fh)]
    ref = rows(ref_dir)
    e = compare_front(rows(run_dir), [("reference", ref_dir, np.array([r["T"] for r in ref]),
                                       np.array([r["Z"] for r in ref]))], T_max)
    return e["front_rms_rel_reference"], e["front_max_rel_reference"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="dam-break")
    ap.add_argument("--resolutions", default="40", help="comma-separated; 'default': the case's own")
    ap.add_argument("--variants", default="wcsph,projection,spook")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="overrides for every variant")
    ap.add_argument("--out", default="results/formulations")
    ap.add_argument("--reference", default=None, help="dam-break: a run directory (e.g. WCSPH at N = 160) for the "
                    "front error against a converged reference")
    a = ap.parse_args(argv)
    fixed = dict(kv.split("=", 1) for kv in a.set)
    names = a.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"--variants: unknown {unknown}; known: {', '.join(VARIANTS)}")
    table = []
    for N in [None if r == "default" else int(r) for r in a.resolutions.split(",")]:
        runs = {n: [] for n in names}
        for k in range(a.repeats):
            for n in names:
                scheme, sets = VARIANTS[n]
                out = os.path.join(a.out, f"{a.case}_{N}", f"{n}_{k}")
                m = run_case(a.case, scheme=scheme, resolution=N, t_end=a.t_end, out=out,
                             overrides={**fixed, **sets}, overwrite=True)
                runs[n].append(m)
                print(f"N={N} {n} round {k}: {m['status']} {m['wall_time_s']:.2f} s, {m['n_steps']} steps", flush=True)
        base = statistics.median(r["wall_time_s"] for r in runs[names[0]])
        for n in names:
            ms = runs[n]
            wall = statistics.median(r["wall_time_s"] for r in ms)
            cs = ms[-1].get("constraint_solver") or {}
            row = dict(case=a.case, N=N, variant=n, status=ms[-1]["status"], wall_s=wall, ratio=wall / base,
                       steps=ms[-1]["n_steps"], iters_per_step=cs.get("vel_iters_per_step"),
                       gn_per_step=cs.get("gn_iters_per_step"), guards=cs.get("guards"),
                       dens_sweeps_per_step=cs.get("dens_sweeps_per_step"),
                       compression_mean=(ms[-1].get("compression") or {}).get("mean"),
                       compression_max=(ms[-1].get("compression") or {}).get("max"), **measures(a.case, ms[-1]))
            if a.reference:
                row["front_rms_rel_reference"], row["front_max_rel_reference"] = front_against(
                    os.path.join(a.out, f"{a.case}_{N}", f"{n}_{a.repeats - 1}"), a.reference)
            table.append(row)
            print(json.dumps(row), flush=True)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, f"{a.case}.json"), "w") as fh:
        json.dump(table, fh, indent=1)


if __name__ == "__main__":
    main()
