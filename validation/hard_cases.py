"""The hard cases of issue 6: Taylor-Green vortex, hydrostatic tank, perturbed still water.

    python validation/hard_cases.py [--cases taylor-green,hydrostatic,still-water-perturbed]
                                    [--schemes wcsph,constrained] [--quick] [--reuse] [--set key=value ...]

Runs the documented runs (RUNS below; ``--quick``: the same at coarse resolution and a
tenth of the time, a smoke test, under validation/results/quick/) into
validation/results/<case>/<scheme>_<label>/ and writes
validation/results/<case>/table.md: each run's status (a failed run keeps its
diagnostic: check and time), steps, wall time and the case's measures at t_end.
Set NUMBA_NUM_THREADS to fix the thread count; wall times include numba compilation
on a cold cache.
"""
import argparse
import json
import os
import sys

from consph.cases import get_case
from consph.run.cli import parse_sets
from consph.errors import RunFailed
from consph.run.simulate import run_case

HERE = os.path.dirname(os.path.abspath(__file__))

# (case, label, resolution, t_end or None for the case default, overrides)
RUNS = [
    ("taylor-green", "Re100_N50_noshift", 50, 2.0, {"Re": 100, "shifting": False}),
    ("taylor-green", "Re100_N50_shifting", 50, 2.0, {"Re": 100, "shifting": True}),
    ("taylor-green", "Re1000_N30_noshift", 30, 5.0, {"Re": 1000, "shifting": False}),
    ("taylor-green", "Re1000_N30_shifting", 30, 5.0, {"Re": 1000, "shifting": True}),
    ("hydrostatic", "N20", 20, None, {}),
    ("still-water-perturbed", "N20", 20, None, {}),
]
MEASURES = {
    "taylor-green": ("decay_rate_err", "L1_v_rel", "L1_vmag_over_max", "nn_p1_over_dx", "disorder"),
    "hydrostatic": ("p_err_rowavg_max_below3h", "p_err_max_below3h", "p_err_rms_below3h",
                    "p_err_filtered_rowavg_max_below3h", "p_err_filtered_rms_below3h", "Ek_over_Ep",
                    "surface_std_over_dx", "surface_range_over_dx", "surface_drop_over_dx", "n_outside_tank"),
}
MEASURES["still-water-perturbed"] = MEASURES["hydrostatic"]
SHIFTING_SCHEMES = ("wcsph", "constrained")      # both integrators apply shifting (consph.sph.shifting)
# runs left out, with the measurement that left them out (a collapsing dt now stops a run: none)
SKIP = {}


def results_dir(quick):
    """validation/results, or validation/results/quick for the smoke test."""
    return os.path.join(HERE, "results", "quick") if quick else os.path.join(HERE, "results")


def run_one(case, scheme, label, n, t_end, overrides, quick, reuse=False):
    if quick:
        n = max(10, n // 4)
        c = get_case(case)
        t_end = (t_end or c.default_t_end(c.Params.from_overrides(overrides))) / 10.0
    out = os.path.join(results_dir(quick), case, f"{scheme}_{label}")
    done = os.path.join(out, "metrics.json")
    if reuse and os.path.exists(done):
        m = json.load(open(done))
        if m.get("status") == "ok" and m["resolution"] == n and (t_end is None or m["t_end"] == t_end):
            return dict(status="ok", n=n, steps=m["n_steps"], wall=m["wall_time_s"], t_end=m["t_end"],
                        errors=m["errors"])
    try:
        m = run_case(case, scheme=scheme, resolution=n, t_end=t_end, out=out, overrides=overrides, quiet=True,
                     overwrite=True)
        return dict(status="ok", n=n, steps=m["n_steps"], wall=m["wall_time_s"], t_end=m["t_end"], errors=m["errors"])
    except RunFailed as exc:
        d = exc.diagnostic
        return dict(status=f"failed ({d['check']}, t = {d['t']:.4g})", n=n, steps=d["step"], wall=float("nan"),
                    t_end=t_end, errors={})


def table(case, rows):
    names = MEASURES[case]
    lines = [f"# {case}: measures at t_end (see consph/cases for their definitions)", "",
             "| run | scheme | N | t_end | status | steps | wall (s) | " + " | ".join(names) + " |",
             "|---|---|---|---|---|---|---|" + "---|" * len(names)]
    for label, scheme, r in rows:
        tag = f"t{r['t_end']:.6g}" if r["t_end"] else ""
        t_end = f"{r['t_end']:.4g}" if r["t_end"] else "default"
        cells = [f"{r['errors'][k + '_' + tag]:.4g}" if k + "_" + tag in r["errors"] else "" for k in names]
        lines.append(f"| {label} | {scheme} | {r['n']} | {t_end} | {r['status']} | {r['steps']} | "
                     f"{r['wall']:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="taylor-green,hydrostatic,still-water-perturbed")
    ap.add_argument("--schemes", default="wcsph,constrained")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="read finished runs' metrics.json instead of rerunning")
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args(argv)
    extra = parse_sets(a.set)
    for case in a.cases.split(","):
        rows = []
        for c, label, n, t_end, over in RUNS:
            if c != case:
                continue
            for scheme in a.schemes.split(","):
                if over.get("shifting") and scheme not in SHIFTING_SCHEMES:
                    continue
                if (case, label, scheme) in SKIP:
                    rows.append((label, scheme, dict(status="not run: " + SKIP[case, label, scheme], n=n, steps="",
                                                     wall=float("nan"), t_end=t_end, errors={})))
                    continue
                r = run_one(case, scheme, label, n, t_end, dict(over, **extra), a.quick, a.reuse)
                rows.append((label, scheme, r))
                print(case, label, scheme, r["status"], r["steps"], f"{r['wall']:.1f}s", flush=True)
        text = table(case, rows)
        os.makedirs(os.path.join(results_dir(a.quick), case), exist_ok=True)
        with open(os.path.join(results_dir(a.quick), case, "table.md"), "w") as fh:
            fh.write(text)
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
