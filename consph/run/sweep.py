"""Sweeps: a grid of runs (schemes x resolutions x swept parameters), one CSV, three figures.

Runs go through a ``concurrent.futures`` executor: local processes by default (one
fresh process per run, so each run's peak memory is its own), or any executor the
caller passes - e.g. ``dask.distributed.Client(address).get_executor()`` or
``mpi4py.futures.MPIPoolExecutor()`` (optional extras, not needed otherwise); the
command line builds those from ``--executor dask:ADDRESS`` or ``--executor mpi``.
A run whose directory already holds a successful ``metrics.json`` with the same
parameters is not run again, so an interrupted sweep resumes where it stopped.
"""
import csv
import itertools
import json
import math
import os
import resource
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from consph.errors import ParameterError, check_range

FIXED = ["scheme", "resolution"]
COLUMNS = ["n_fluid", "n_wall", "n_steps", "dt_min", "dt_max", "wall_time_s", "run_time_s", "cpu_time_s", "particle_steps_per_s",
           "peak_memory_mb", "status", "headline_error", "headline_value"]
# measured by the worker process, kept beside metrics.json (one number per file)
RESOURCES = ("peak_memory_mb", "cpu_time_s")


def grid(schemes, resolutions, sweeps):
    """List of run specs: dicts scheme, resolution and one value of each swept parameter."""
    keys = list(sweeps)
    out = []
    for scheme, res in itertools.product(schemes, resolutions):
        for values in itertools.product(*(sweeps[k] for k in keys)):
            out.append(dict(scheme=scheme, resolution=int(res), **dict(zip(keys, values))))
    return out


def validate(case, specs, fixed, t_end):
    """Every point of the grid built as a run builds it (scheme, parameters, resolution, t_end), before the first
    run: a bad value refuses the whole sweep (ParameterError) rather than failing in a worker after others ran."""
    from consph.cases import get_case
    from consph.errors import check_integer
    from consph.schemes import get_scheme
    c = get_case(case)
    if t_end is not None:
        check_range("t_end", t_end, 0.0, lo_open=True)
    for spec in specs:
        get_scheme(spec["scheme"])
        check_integer("--resolutions", spec["resolution"], 1)
        c.Params.from_overrides(dict(fixed, **{k: v for k, v in spec.items() if k not in FIXED})).for_scheme(
            spec["scheme"])


def run_dir(root, spec):
    tag = "_".join(f"{k}{v}" for k, v in spec.items() if k not in FIXED)
    return os.path.join(root, "runs", f"{spec['scheme']}_N{spec['resolution']}" + (f"_{tag}" if tag else ""))


def _done(path, spec, fixed):
    try:
        m = json.load(open(os.path.join(path, "metrics.json")))
    except (OSError, ValueError):
        return None
    wanted = dict(fixed, **{k: v for k, v in spec.items() if k not in FIXED})
    same = all(_same(m["params"].get(k), v) for k, v in wanted.items())
    return m if m.get("status") == "ok" and same and m["scheme"] == spec["scheme"] else None


def _same(a, b):
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return list(np.atleast_1d(a)) == list(np.atleast_1d(b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-12)
    return a == b


def _one(case, spec, t_end, fixed, path):
    """Worker: run one point of the grid; returns its metrics (also on failure)."""
    from consph.errors import RunFailed
    from consph.run.simulate import run_case
    overrides = dict(fixed, **{k: v for k, v in spec.items() if k not in FIXED})
    cpu0 = time.process_time()
    try:
        m = run_case(case, scheme=spec["scheme"], resolution=spec["resolution"], t_end=t_end, out=path,
                     overrides=overrides, quiet=True, overwrite=True)       # the sweep's own folder: a point redone
    except RunFailed:
        m = json.load(open(os.path.join(path, "metrics.json")))
    # CPU time of run_case (all threads, user + system): what contention from other jobs on
    # the machine inflates least.  It spans a little more than wall_time_s: also the case's
    # pictures and files written after the timed loop (about 1 s for a dam break).  Peak RSS:
    # one fresh process per run with the local executor, so the peak is the run's own
    m["cpu_time_s"] = time.process_time() - cpu0
    m["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for k in RESOURCES:
        with open(os.path.join(path, k), "w") as fh:
            fh.write(f"{m[k]:.3f}\n")
    return m


def run_sweep(case, schemes, resolutions, sweeps=None, fixed=None, t_end=None, out=None, jobs=1, executor=None):
    """Run the grid and write ``out/sweep.csv`` and the figures; returns the CSV rows.

    Parameters
    ----------
    case : str; schemes : list of str; resolutions : list of int
    sweeps : dict name -> list of values (swept); fixed : dict name -> value (``--set``)
    executor : a concurrent.futures.Executor, or None for local processes (``jobs`` of them)
    """
    if not schemes or not resolutions:
        raise ParameterError("--schemes/--resolutions", (schemes, resolutions), "at least one of each")
    sweeps, fixed = dict(sweeps or {}), dict(fixed or {})
    specs = grid(schemes, resolutions, sweeps)
    validate(case, specs, fixed, t_end)
    out = out or os.path.join("results", f"sweep-{case}")
    os.makedirs(out, exist_ok=True)
    results, todo = {}, []
    for i, spec in enumerate(specs):
        path = run_dir(out, spec)
        m = _done(path, spec, fixed)
        if m is not None:
            for k in RESOURCES:
                f = os.path.join(path, k)
                m[k] = float(open(f).read()) if os.path.exists(f) else float("nan")
            results[i] = m
        else:
            todo.append((i, spec, path))
    # resolution-major order: the schemes' runs alternate in time, so contention hits both alike
    todo.sort(key=lambda t: (t[1]["resolution"], schemes.index(t[1]["scheme"]), t[0]))
    own = executor is None and todo
    ex = executor or (ProcessPoolExecutor(max_workers=max(1, int(jobs)), max_tasks_per_child=1) if todo else None)
    try:
        futures = {ex.submit(_one, case, spec, t_end, fixed, path): i for i, spec, path in todo}
        for fut, i in futures.items():
            results[i] = fut.result()
    finally:
        if own:
            ex.shutdown()
    rows = [_row(specs[i], results[i], sweeps) for i in range(len(specs))]
    write_csv(os.path.join(out, "sweep.csv"), rows)
    from consph.analysis.figures import draw_all
    draw_all(out, rows, case)
    return rows


def _run_time(m):
    """wall_time_s less numba's compilations and cache loads (metrics.json compile.jit_time_s): what the runs' cost
    figures fit (issue 31, item 7)."""
    w, jit = m.get("wall_time_s"), (m.get("compile") or {}).get("jit_time_s")
    return float("nan") if w is None or jit is None else w - jit


def _or_nan(v):
    return float("nan") if v is None else v      # an error not measured (metrics.json "not_measured" says why)


def _row(spec, m, sweeps):
    r = {k: spec[k] for k in FIXED}
    r.update({k: spec[k] for k in sweeps})
    dt = m.get("dt") or {}
    r.update(n_fluid=m.get("n_fluid"), n_wall=m.get("n_wall"), n_steps=m.get("n_steps"),
             dt_min=dt.get("min", float("nan")), dt_max=dt.get("max", float("nan")),
             wall_time_s=m.get("wall_time_s"), run_time_s=_run_time(m), cpu_time_s=m.get("cpu_time_s", float("nan")), particle_steps_per_s=m.get("particle_steps_per_s", float("nan")),
             peak_memory_mb=m.get("peak_memory_mb", float("nan")), status=m.get("status"),
             headline_error=m.get("headline_error", ""),
             headline_value=_or_nan(m.get("errors", {}).get(m.get("headline_error", ""))))
    for k, v in sorted(m.get("errors", {}).items()):
        r[k] = v
    return r


def write_csv(path, rows):
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    os.replace(tmp, path)


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def executor_from_spec(spec, jobs):
    """An executor from ``--executor``: 'local' (None), 'dask:ADDRESS' or 'mpi'."""
    if spec in (None, "", "local"):
        return None
    if spec.startswith("dask:"):
        try:
            from dask.distributed import Client
        except ImportError:
            raise ParameterError("--executor", spec, "dask.distributed installed (pip install 'consph[dask]')") from None
        return Client(spec[5:]).get_executor()
    if spec == "mpi":
        try:
            from mpi4py.futures import MPIPoolExecutor
        except ImportError:
            raise ParameterError("--executor", spec, "mpi4py installed (pip install 'consph[mpi]')") from None
        return MPIPoolExecutor()
    raise ParameterError("--executor", spec, "local, dask:ADDRESS or mpi")
