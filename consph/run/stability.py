"""Stability maps: the largest stable CFL number of a case and scheme, and for WCSPH the
smallest stable c0_factor, by bisection over short runs (``consph stability``).

A trial is one :func:`consph.run.simulate.run_case` run to ``t_end`` with one parameter
changed; it is *stable* when it reaches t_end without :class:`~consph.errors.RunFailed`
(the checks of :mod:`consph.schemes.diagnostics`: nan, escaped, penetration, density, and the
constrained scheme's "constraint solve").  The search assumes that stability is monotone
in the parameter (every trial is kept, so a map shows where it is not):

1. the bold end of the range (largest cfl, smallest c0_factor): stable -> the result is that
   end, reported as a bound ("stable over the whole allowed range");
2. the safe end: unstable -> no stable value in the range;
3. otherwise ``runs - 2`` bisections at the geometric mean of the bracket, so the bracket
   ratio shrinks to (hi/lo)^(1/2^(runs-2)) (cfl in [0.05, 1], 7 runs: 10 %).

Time steps are compared in the WCSPH acoustic unit tau = h / (c0 + u_ref), c0 = c0_factor
u_ref with the case's default c0_factor (consph.schemes.timestep: WCSPH dt = cfl h / (c0 + |v|max)),
over the mean step of a trial, dt_mean = t_end / n_steps: C_ac = dt_mean / tau.  For a WCSPH
run C_ac is about its cfl (less while |v|max > u_ref); for the constrained scheme, whose dt is
a flow limit cfl h / max(|v|max, u_ref) capped by the force limit 0.25 sqrt(h / |f|max), it is
the acoustic Courant number that its step would have in WCSPH.

Range: cfl is searched within (0, 1], the range consph.cases.base.CaseParams admits.  A
scheme stable at cfl = 1 is reported as stable over the whole range ("range end"): its limit
lies beyond what can be asked for.  (A forced ``dt`` is no way round: consph.schemes.timestep.check_forced
refuses one above the limits at t = 0, on the dam break 0.0027 s for the constrained scheme at
N = 20, below the 0.0082 s its adaptive step reaches at cfl = 1.)  On the dam break (N = 20,
cfl = 1) every step of the constrained scheme is set by the force limit, not by cfl, so its
stability limit lies beyond what the time-step controller admits.  Note that run_case lands a
step on every output time: a case's row spacing caps the step (dam break: output_dT = 0.05,
0.0043 s), so a search for large steps raises it (validation/stability.py).
"""
import json
import math
import os
import time

from consph.errors import ParameterError, RunFailed, check_range

SEARCHES = {
    # parameter: (default range, the direction in which runs become unstable)
    "cfl": ((0.05, 1.0), "up"),
    "c0_factor": ((1.0, None), "down"),       # None: the case's default c0_factor
}


def _fmt(v):
    return f"{v:.4g}"


def run_trial(case, scheme, resolution, t_end, overrides, out):
    """One run; a dict with value, status ('ok' or 'failed'), check, step, t, particle, detail,
    n_steps, dt_mean, dt_max (s, ok runs), wall_s (s)."""
    from consph.run.simulate import run_case
    t0 = time.perf_counter()
    row = {"status": "ok", "check": "", "step": None, "t": None, "particle": None, "detail": ""}
    try:
        m = run_case(case, scheme=scheme, resolution=resolution, t_end=t_end, out=out, overrides=overrides,
                     quiet=True, overwrite=True)                             # the search's own trial folder
        row.update(n_steps=m["n_steps"], dt_mean=m["t_end"] / m["n_steps"], dt_max=m["dt"]["max"],
                   t_end=m["t_end"], h=m["params"]["h"])
    except RunFailed as exc:
        d = exc.diagnostic
        row.update(status="failed", check=d["check"], step=d["step"], t=d["t"], particle=d["particle"],
                   detail=d["detail"], n_steps=d["step"], dt_mean=d["t"] / max(d["step"], 1), dt_max=None)
    row["wall_s"] = time.perf_counter() - t0
    return row


def bisect(case, scheme, param, lo, hi, runs=7, resolution=None, t_end=None, overrides=None, out=None,
           log=None):
    """Bisect ``param`` in [lo, hi] on a log scale (see the module docstring); returns a dict
    with the trials (in run order), the stable and failing bracket ends and the first failure
    beyond the stable end."""
    up = SEARCHES[param][1] == "up"
    bold, safe = (hi, lo) if up else (lo, hi)
    out = out or os.path.join("results", "stability", f"{case}-{scheme}")
    trials = []

    def trial(value):
        ov = dict(overrides or {}, **{param: value})
        row = {"param": param, "value": value}
        row.update(run_trial(case, scheme, resolution, t_end, ov, os.path.join(out, "trials", f"{param}_{value:.6g}")))
        trials.append(row)
        if log:
            log(f"{case} {scheme} {param}={_fmt(value)}: {row['status']}"
                + (f" ({row['check']} at step {row['step']}, t = {row['t']:.4g} s)" if row["status"] != "ok" else
                   f" ({row['n_steps']} steps)") + f" [{row['wall_s']:.1f} s]")
        return row["status"] == "ok"

    stable = failing = None
    if trial(bold):
        stable = bold
    elif not trial(safe):
        failing = safe
    else:
        stable, failing = safe, bold
        for _ in range(max(runs - 2, 0)):
            mid = math.sqrt(stable * failing)
            if trial(mid):
                stable = mid
            else:
                failing = mid
    first = next((t for t in trials if t["value"] == failing), None)
    best = next((t for t in trials if t["value"] == stable), None)
    return {"case": case, "scheme": scheme, "param": param, "range": [lo, hi], "direction": "up" if up else "down",
            "stable": stable, "failing": failing, "bound_only": stable == bold, "trials": trials,
            "stable_trial": best, "first_failure": None if first is None else {k: first[k] for k in (
                "value", "check", "step", "t", "particle", "detail")}}


def stability(case, scheme=None, resolution=None, t_end=None, overrides=None, runs=7, cfl_range=None,
              c0_range=None, c0=True, out=None, log=None):
    """The stability map of ``case`` with ``scheme``: the cfl search, and for WCSPH (``c0``) the
    c0_factor search at the cfl of ``overrides`` (or the default); writes ``stability.json`` and
    ``stability.md`` into ``out`` and returns the result dict."""
    from consph.cases import get_case
    from consph.schemes import get_scheme
    c = get_case(case)
    scheme = scheme or c.default_scheme
    get_scheme(scheme)
    params = c.Params.from_overrides(overrides).for_scheme(scheme)     # bad overrides fail here, before any run
    check_range("runs", runs, 2, 50)
    if t_end is not None:
        check_range("t_end", t_end, 0.0, lo_open=True)
    resolution = c.default_resolution if resolution is None else resolution
    c.check_resolution(resolution)
    out = out or os.path.join("results", "stability", f"{case}-{scheme}")
    os.makedirs(out, exist_ok=True)
    lo, hi = _range("cfl", cfl_range or SEARCHES["cfl"][0], 1e-4, 1.0)
    scene = c.scene(params, resolution)
    res = {"case": case, "scheme": scheme, "resolution": resolution,
           "t_end": c.default_t_end(params) if t_end is None else float(t_end),
           "h": scene.h, "u_ref": scene.u_ref, "c0_factor_default": c.Params().c0_factor,
           "overrides": dict(overrides or {}), "runs": runs}
    res["tau_acoustic"] = scene.h / ((res["c0_factor_default"] + 1.0) * scene.u_ref)
    res["cfl"] = bisect(case, scheme, "cfl", lo, hi, runs, resolution, t_end, overrides, out, log)
    if c0 and scheme == "wcsph":
        lo, hi = _range("c0_factor", c0_range or (1.0, params.c0_factor), 1.0, 1000.0)
        res["c0_factor"] = bisect(case, scheme, "c0_factor", lo, hi, runs, resolution, t_end, overrides, out, log)
    for key in ("cfl", "c0_factor"):
        if key in res:
            for tr in res[key]["trials"]:
                tr["C_ac"] = tr["dt_mean"] / res["tau_acoustic"] if tr["status"] == "ok" else None
    with open(os.path.join(out, "stability.json"), "w") as f:
        json.dump(res, f, indent=1)
    with open(os.path.join(out, "stability.md"), "w") as f:
        f.write(markdown([res]))
    from consph.analysis.figures import draw_stability
    draw_stability(os.path.join(out, "stability.png"), res)
    return res


def _range(name, rng, lo_min, hi_max):
    if len(rng) != 2:
        raise ParameterError(name + " range", rng, "two numbers lo,hi")
    lo, hi = (check_range(name + " range", float(v), lo_min, hi_max) for v in rng)
    if not lo < hi:
        raise ParameterError(name + " range", list(rng), f"lo < hi within [{lo_min}, {hi_max}]")
    return lo, hi


_SEARCH_NAMES = {"cfl": "largest stable cfl", "c0_factor": "smallest stable c0_factor"}


def summary_row(res, key):
    """One table row (dict of strings) of a search ``key`` ('cfl' or 'c0_factor') of a result."""
    s = res[key]
    best = s["stable_trial"]
    ff = s["first_failure"]
    if s["stable"] is None:
        value = f"none in [{_fmt(s['range'][0])}, {_fmt(s['range'][1])}]"
    else:
        value = _fmt(s["stable"]) + (" (range end)" if s["bound_only"] else "")
    fail = "-" if ff is None else f"{_fmt(ff['value'])}: {ff['check']} at step {ff['step']}, t = {ff['t']:.3g} s"
    return {"case": res["case"], "scheme": res["scheme"], "N": str(res["resolution"]), "t_end (s)": f"{res['t_end']:.4g}",
            "search": _SEARCH_NAMES[key], "value": value,
            "dt_mean (s)": "-" if best is None else f"{best['dt_mean']:.3g}",
            "dt_max (s)": "-" if best is None or best["dt_max"] is None else f"{best['dt_max']:.3g}",
            "C_ac": "-" if best is None or best.get("C_ac") is None else f"{best['C_ac']:.3g}",
            "first failure beyond": fail, "runs": str(len(s["trials"]))}


def markdown(results):
    """A Markdown table of the searches of ``results`` (stability() dicts)."""
    rows = [summary_row(r, k) for r in results for k in ("cfl", "c0_factor") if k in r]
    if not rows:
        return ""
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(r[c] for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"
