"""Shared part of the validation scripts: run a case's documented sweep, write its tables.

Each ``validation/<case>.py`` names its defaults and calls :func:`main`.  The runs go
through :func:`consph.run.sweep.run_sweep` into ``validation/results/<case>/`` (``runs/``,
``sweep.csv``, the sweep figures), so an interrupted study resumes without redoing
finished runs.  :func:`main` then writes ``table.md`` (the speed-against-error table,
the fitted orders and the equal-error comparison of the schemes) and ``summary.json``
(the same numbers, read by ``paper_figures``).
"""
import argparse
import json
import math
import os

import numpy as np

from consph.run.cli import parse_sets, parse_sweeps
from consph.run.sweep import run_sweep
from consph.analysis.figures import fit_power

HERE = os.path.dirname(os.path.abspath(__file__))


def results_dir(case):
    return os.path.join(os.environ.get("CONSPH_VALIDATION_RESULTS", os.path.join(HERE, "results")), case)


def _f(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def pareto(wall, err):
    """Lower-left envelope of (wall, err): points sorted by wall whose error beats every cheaper one."""
    pts = sorted((w, e) for w, e in zip(wall, err) if w > 0 and e > 0 and math.isfinite(w) and math.isfinite(e))
    front, best = [], float("inf")
    for w, e in pts:
        if e < best:
            front.append((w, e))
            best = e
    return front


def time_at_error(front, e):
    """Wall time at error ``e`` on a front, interpolated linearly in log-log; nan outside it."""
    if not front:
        return float("nan")
    ws, es = np.log([p[0] for p in front]), np.log([p[1] for p in front])
    le = math.log(e)
    if len(front) == 1:
        return front[0][0] if math.isclose(le, es[0]) else float("nan")
    if le > es[0] + 1e-12 or le < es[-1] - 1e-12:
        return float("nan")
    return float(math.exp(np.interp(le, es[::-1], ws[::-1])))


def equal_error(fronts, a, b, n=9):
    """Wall-time ratio a / b at equal error over the errors both fronts cover (log-spaced levels).

    Returns a list of (error, t_a, t_b, t_a / t_b) and the crossing errors where the ratio passes 1.
    """
    fa, fb = fronts.get(a, []), fronts.get(b, [])
    if len(fa) < 2 or len(fb) < 2:
        return [], []
    hi = min(fa[0][1], fb[0][1])
    lo = max(fa[-1][1], fb[-1][1])
    if lo >= hi:
        return [], []
    levels = np.exp(np.linspace(math.log(hi), math.log(lo), n))
    rows = [(float(e), time_at_error(fa, e), time_at_error(fb, e)) for e in levels]
    rows = [(e, ta, tb, ta / tb) for e, ta, tb in rows if ta > 0 and tb > 0]
    cross = []
    for (e0, _, _, r0), (e1, _, _, r1) in zip(rows, rows[1:]):
        if (r0 - 1.0) * (r1 - 1.0) < 0:
            s = math.log(r0) / (math.log(r0) - math.log(r1))
            cross.append(float(math.exp(math.log(e0) + s * (math.log(e1) - math.log(e0)))))
    return rows, cross


def summarise(rows, keys):
    """Fitted orders (per scheme, per error key), step-time exponents and Pareto fronts."""
    out = {"orders": {}, "pairwise_orders": {}, "step_time_exponent": {}, "fronts": {}}
    schemes = list(dict.fromkeys(r["scheme"] for r in rows))
    for s in schemes:
        rs = sorted((r for r in rows if r["scheme"] == s and r.get("status") == "ok"), key=lambda r: _f(r["resolution"]))
        n = [_f(r["resolution"]) for r in rs]
        for k in keys:
            e = [_f(r.get(k)) for r in rs]
            out["orders"].setdefault(s, {})[k] = -fit_power(n, e)[0]
            out["pairwise_orders"].setdefault(s, {})[k] = [
                math.log(e0 / e1) / math.log(n1 / n0) if e0 > 0 and e1 > 0 else float("nan")
                for n0, n1, e0, e1 in zip(n, n[1:], e, e[1:])]
        t = [_f(r["wall_time_s"]) / max(_f(r["n_steps"]), 1.0) for r in rs]
        out["step_time_exponent"][s] = fit_power([_f(r["n_fluid"]) for r in rs], t)[0]
        e = [_f(r["headline_value"]) for r in rs]
        out["fronts"][s] = pareto([_f(r["wall_time_s"]) for r in rs], e)
        out.setdefault("fronts_cpu", {})[s] = pareto([_f(r.get("cpu_time_s")) for r in rs], e)
    if len(schemes) >= 2:
        a, b = schemes[-1], schemes[0]
        for key, fronts in (("equal_error", out["fronts"]), ("equal_error_cpu", out["fronts_cpu"])):
            ratios, cross = equal_error(fronts, a, b)
            out[key] = {"a": a, "b": b, "rows": ratios, "crossings": cross}
    return out


def write_table(path, case, rows, keys, summary, note):
    ok = [r for r in rows if r.get("status") == "ok"]
    head = rows[0].get("headline_error", "") if rows else ""
    commits = sorted({r.get("git_commit", "") or "?" for r in rows})
    lines = [f"# {case}: speed against error", "", note, "",
             f"Headline error: `{head}`.  Git commit(s) of the runs: {', '.join(c[:10] for c in commits)}.", "",
             "| scheme | N | n_fluid | steps | dt max (s) | wall (s) | CPU (s) | particle-steps/s | peak MB | "
             + " | ".join(f"`{k}`" for k in keys) + " |",
             "|---|---|---|---|---|---|---|---|---|" + "---|" * len(keys)]
    for r in rows:
        if r.get("status") != "ok":
            lines.append(f"| {r['scheme']} | {r['resolution']} | {r.get('status')} |" + " |" * (8 + len(keys)))
            continue
        lines.append(f"| {r['scheme']} | {r['resolution']} | {r['n_fluid']} | {r['n_steps']} | {_f(r['dt_max']):.2e} | "
                     f"{_f(r['wall_time_s']):.1f} | {_f(r.get('cpu_time_s')):.1f} | {_f(r['particle_steps_per_s']):.3g} | {_f(r['peak_memory_mb']):.0f} | "
                     + " | ".join(f"{_f(r.get(k)):.3e}" for k in keys) + " |")
    lines += ["", "Observed order (least squares over all N; between successive N in brackets):", "",
              "| scheme | measure | order | pairwise |", "|---|---|---|---|"]
    for s, d in summary["orders"].items():
        for k, v in d.items():
            pw = ", ".join(f"{p:.2f}" for p in summary["pairwise_orders"][s][k])
            lines.append(f"| {s} | `{k}` | {v:.2f} | {pw} |")
    lines += ["", "Wall time per step ~ n_fluid^k: " + ", ".join(
        f"{s} k = {k:.2f}" for s, k in summary["step_time_exponent"].items())]
    schemes = list(dict.fromkeys(r["scheme"] for r in ok))
    if len(schemes) >= 2:
        a, b = schemes[-1], schemes[0]
        by = {(r["scheme"], int(r["resolution"])): r for r in ok}
        lines += ["", f"Same resolution: cost ratios {a} / {b} and the two headline errors.", "",
                  f"| N | steps {a} / {b} | wall ratio | CPU ratio | {head} {a} | {head} {b} |", "|---|---|---|---|---|---|"]
        for n in sorted({n for s, n in by if (a, n) in by and (b, n) in by}):
            ra, rb = by[(a, n)], by[(b, n)]
            lines.append(f"| {n} | {ra['n_steps']} / {rb['n_steps']} | {_f(ra['wall_time_s']) / _f(rb['wall_time_s']):.3g} | "
                         f"{_f(ra.get('cpu_time_s')) / _f(rb.get('cpu_time_s')):.3g} | {_f(ra['headline_value']):.3e} | "
                         f"{_f(rb['headline_value']):.3e} |")
    for key, what in (("equal_error", "wall time"), ("equal_error_cpu", "CPU time")):
        eq = summary.get(key)
        if not eq:
            continue
        lines += ["", (f"Equal-error comparison on the Pareto fronts (log-log interpolation of `{head}` "
                       f"against {what}): ratio = t_{eq['a']} / t_{eq['b']}."), "",
                  f"| {head} | t {eq['a']} (s) | t {eq['b']} (s) | ratio |", "|---|---|---|---|"]
        lines += [f"| {e:.3e} | {ta:.3g} | {tb:.3g} | {r:.3g} |" for e, ta, tb, r in eq["rows"]]
        lines += ["", "Crossings (ratio = 1) at error: " + (", ".join(f"{c:.3e}" for c in eq["crossings"])
                                                            or "none in the common range")]
        if not eq["rows"]:
            lines += ["(the fronts share no error range)"]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return lines


def main(case, argv=None, resolutions="10,20,40,80", schemes="wcsph,constrained", keys=(), t_end=None,
         note="", extra=None):
    """Command line of a validation script: run the sweep, write table.md and summary.json."""
    ap = argparse.ArgumentParser(description=f"validation study of {case}")
    ap.add_argument("--schemes", default=schemes)
    ap.add_argument("--resolutions", default=resolutions)
    ap.add_argument("--t-end", type=float, default=t_end)
    ap.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=None, help="results folder (default validation/results/<case>)")
    a = ap.parse_args(argv)
    out = a.out or results_dir(case)
    res = [int(r) for r in a.resolutions.split(",")]
    rows = run_sweep(case, a.schemes.split(","), res, sweeps=parse_sweeps(a.sweep), fixed=parse_sets(a.set),
                     t_end=a.t_end, out=out, jobs=a.jobs)
    for r in rows:
        try:
            from consph.run.sweep import run_dir
            spec = {k: r[k] for k in ["scheme", "resolution"] + list(parse_sweeps(a.sweep))}
            r["run_dir"] = run_dir(out, spec)
            m = json.load(open(os.path.join(r["run_dir"], "metrics.json")))
            r["git_commit"] = (m.get("provenance") or {}).get("git_commit")
            r["threads"] = (m.get("provenance") or {}).get("threads")
        except (OSError, ValueError, KeyError):
            pass
    keys = list(keys) or sorted({k for r in rows for k in r if k.startswith(("L2_", "front_", "p_"))})
    summary = summarise(rows, keys)
    threads = sorted({str(r.get("threads")) for r in rows})
    note = (note + " " if note else "") + (f"Timings: {', '.join(threads)} numba thread(s), --jobs {a.jobs}, "
                                           "on a 2-core machine shared with other jobs (contention); the schemes' "
                                           "runs alternate in time (resolution-major order).")
    lines = write_table(os.path.join(out, "table.md"), case, rows, keys, summary, note)
    with open(os.path.join(out, "summary.json"), "w") as fh:
        json.dump(dict(case=case, keys=keys, **summary), fh, indent=1)
    if extra is not None:
        extra(out, rows)
    print("\n".join(lines))
    return 0
