"""Dam-break self-convergence: each run's front history against the finest run of each scheme.

The front error against the experiments mixes numerical error with the difference between
the model and the experiment (a start delay, the gate, 3D effects), and it does not
fall with resolution; the numerical error alone is measured here as the RMS of
(Z(T) - Z_ref(T)) / Z_ref(T) over the history rows T <= 3 (the experiments' range),
Z_ref being the finest run of a scheme.  Writes ``self_convergence.md`` and
``self_convergence.json`` beside ``sweep.csv``.
"""
import csv
import json
import math
import os

import numpy as np

from consph.run.sweep import run_dir
from consph.analysis.figures import fit_power

T_MAX = 3.0


def _front(path):
    with open(os.path.join(path, "timeseries.csv")) as fh:
        rows = list(csv.DictReader(fh))
    return np.array([float(r["T"]) for r in rows]), np.array([float(r["Z"]) for r in rows])


def rms_rel(a, b):
    """RMS relative difference of front a against front b on b's rows with T <= T_MAX."""
    (Ta, Za), (Tb, Zb) = a, b
    m = (Tb <= T_MAX) & (Tb <= Ta[-1])
    return float(np.sqrt(np.mean(((np.interp(Tb[m], Ta, Za) - Zb[m]) / Zb[m]) ** 2)))


def export(out, rows):
    ok = [r for r in rows if r.get("status") == "ok"]
    if len({(r["scheme"], int(r["resolution"])) for r in ok}) < len(ok):
        print("self-convergence: skipped (a swept parameter: several runs per scheme and N)")
        return
    schemes = list(dict.fromkeys(r["scheme"] for r in ok))
    fronts = {(r["scheme"], int(r["resolution"])): _front(r.get("run_dir") or run_dir(out, {"scheme": r["scheme"], "resolution": int(r["resolution"])}))
              for r in ok}
    finest = {s: max(n for t, n in fronts if t == s) for s in schemes}
    refs = [(s, finest[s]) for s in schemes]
    res = {"T_max": T_MAX, "references": [f"{s}_N{n}" for s, n in refs], "runs": [], "orders": {}}
    for r in ok:
        key = (r["scheme"], int(r["resolution"]))
        d = {"scheme": key[0], "resolution": key[1], "wall_time_s": float(r["wall_time_s"]),
             "cpu_time_s": float(r.get("cpu_time_s") or "nan")}
        for s, n in refs:
            d[f"vs_{s}_N{n}"] = rms_rel(fronts[key], fronts[(s, n)]) if key != (s, n) else float("nan")
        res["runs"].append(d)
    for s in schemes:                 # order against the scheme's own finest run (that run excluded)
        rs = [d for d in res["runs"] if d["scheme"] == s and d["resolution"] != finest[s]]
        res["orders"][s] = -fit_power([d["resolution"] for d in rs], [d[f"vs_{s}_N{finest[s]}"] for d in rs])[0]
    lines = ["# dam-break: front self-convergence", "",
             f"RMS of (Z - Z_ref) / Z_ref over the history rows T <= {T_MAX}, Z_ref the finest run of each scheme.", "",
             "| scheme | N | wall (s) | CPU (s) | " + " | ".join(f"vs {s} N={n}" for s, n in refs) + " |",
             "|---|---|---|---|" + "---|" * len(refs)]
    for d in res["runs"]:
        lines.append(f"| {d['scheme']} | {d['resolution']} | {d['wall_time_s']:.1f} | {d['cpu_time_s']:.1f} | "
                     + " | ".join("-" if math.isnan(d[f"vs_{s}_N{n}"]) else f"{d[f'vs_{s}_N{n}']:.3e}" for s, n in refs)
                     + " |")
    lines += ["", "Observed order against the scheme's own finest run: "
              + ", ".join(f"{s} {k:.2f}" for s, k in res["orders"].items())]
    if len(schemes) >= 2:
        import study
        a, b = schemes[-1], schemes[0]
        res["equal_error"] = {}
        for s, n in refs:
            col = f"vs_{s}_N{n}"
            for clock in ("cpu_time_s", "wall_time_s"):
                fronts = {t: study.pareto([d[clock] for d in res["runs"] if d["scheme"] == t],
                                          [d[col] for d in res["runs"] if d["scheme"] == t]) for t in (a, b)}
                rows_, cross = study.equal_error(fronts, a, b, n=5)
                res["equal_error"][f"{col}_{clock}"] = {"rows": rows_, "crossings": cross, "fronts": fronts}
                lines += ["", (f"Equal error against {s} N={n} ({clock}, Pareto fronts, log-log interpolation): "
                               f"ratio = t_{a} / t_{b}"), "", "| error | t " + a + " (s) | t " + b + " (s) | ratio |",
                          "|---|---|---|---|"]
                lines += [f"| {e:.3e} | {ta:.3g} | {tb:.3g} | {r:.3g} |" for e, ta, tb, r in rows_]
                lines += ["", "Crossings: " + (", ".join(f"{c:.3e}" for c in cross) or "none in the common range")]
    with open(os.path.join(out, "self_convergence.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(out, "self_convergence.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    print("\n".join(lines))
