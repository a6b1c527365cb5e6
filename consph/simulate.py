"""Run a case with a scheme: the time loop, outputs and metrics (the CLI calls this).

:func:`run_case` resolves parameters, builds the scene and integrator, steps to
t_end landing exactly on the case's output times, measures errors there, and
writes ``metrics.json``, ``final.npz`` and the VTU series into ``out``.  A run that
fails keeps what it wrote and adds ``metrics.json`` with ``status: failed`` and the
diagnostic before re-raising :class:`~consph.errors.RunFailed`.
"""
import os
import sys
import time

from .cases import get_case
from .errors import ParameterError, RunFailed, check_range
from .io import VtkSeries, provenance, write_json, write_series, write_state
from .wcsph import WCSPH, WCSPHParams


def make_wcsph(scene, p):
    return WCSPH(scene, WCSPHParams(c0=p.c0_factor * scene.u_ref, cfl=p.cfl, dt=p.dt,
                                    rho_err_bound=p.rho_err_bound))


SCHEMES = {"wcsph": make_wcsph}


def get_scheme(name):
    if name == "constrained" and name not in SCHEMES:
        from .constrained import make_constrained  # registers lazily: WCSPH runs never import it
        SCHEMES[name] = make_constrained
    try:
        return SCHEMES[name]
    except KeyError:
        raise ParameterError("scheme", name, "one of wcsph, constrained") from None


def _progress(total, quiet):
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit="s", unit_scale=False, bar_format="{l_bar}{bar}| t={n:.4g}/{total:.4g} s [{elapsed}<{remaining}]")


def run_case(case, scheme=None, resolution=None, t_end=None, out=None, overrides=None, quiet=True):
    """Run ``case`` (a name) and return its metrics dict; see the module docstring."""
    c = get_case(case)
    params = c.Params.from_overrides(overrides)
    scheme = scheme or c.default_scheme
    make = get_scheme(scheme)
    resolution = c.default_resolution if resolution is None else resolution
    t_end = c.default_t_end(params) if t_end is None else float(check_range("t_end", t_end, 0.0, lo_open=True))
    out = out or os.path.join("results", c.name)
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    scene = c.scene(params, resolution)
    sim = make(scene, params)
    measure_at = set(c.output_times(params, t_end)) | {t_end}
    series_at = set(c.series_times(params, t_end))
    snap_at = set(c.snapshot_times(params, t_end))
    times = sorted(t for t in measure_at | series_at | snap_at if 0.0 < t <= t_end)
    vtk = VtkSeries(os.path.join(out, "vtk"))
    vtk.write(sim)
    errors, dts, k, rows, snaps = {}, [], 0, [], []
    meta = dict(case=c.name, scheme=scheme, dim=scene.dim, n_fluid=sim.nf, n_wall=scene.particles.n - sim.nf,
                resolution=resolution, t_end=t_end, params=dict(params.as_dict(), resolution=resolution,
                                                                    scheme=scheme, t_end=t_end, **sim.resolved()))
    if 0.0 in series_at:
        rows.append(c.record(sim, params))
    if 0.0 in snap_at:
        snaps.append(c.snapshot(sim, params))
    bar = _progress(t_end, quiet)
    try:
        while k < len(times):
            dt = min(sim.stable_dt(), times[k] - sim.t)
            landing = dt >= times[k] - sim.t - 1e-12 * max(1.0, times[k])
            sim.step(dt)
            dts.append(dt)
            if bar is not None:
                bar.update(dt)
            if landing:
                sim.t = tk = times[k]
                if tk in measure_at:
                    errors.update(c.measure(sim, params))
                if tk in series_at:
                    rows.append(c.record(sim, params))
                if tk in snap_at:
                    snaps.append(c.snapshot(sim, params))
                if tk in measure_at and (params.vtk_every == 0 or sim.n_steps % params.vtk_every):
                    vtk.write(sim)
                k += 1
            if params.vtk_every and sim.n_steps % params.vtk_every == 0:
                vtk.write(sim)
            if hasattr(sim, "log_step"):
                sim.log_step(out)
    except RunFailed as exc:
        wall = time.perf_counter() - t0
        write_series(os.path.join(out, "timeseries.csv"), rows)
        write_state(os.path.join(out, "failed_state.npz"), sim)
        write_json(os.path.join(out, "metrics.json"), dict(
            meta, status="failed", failure=exc.diagnostic, n_steps=sim.n_steps, errors=errors,
            wall_time_s=wall, provenance=provenance()))
        raise
    finally:
        if bar is not None:
            bar.close()
        if hasattr(sim, "close_log"):
            sim.close_log()
    wall = time.perf_counter() - t0
    write_series(os.path.join(out, "timeseries.csv"), rows)
    errors.update(c.finish(out, rows, snaps, params))
    metrics = dict(meta, status="ok", n_steps=sim.n_steps,
                   dt={"min": min(dts), "max": max(dts)}, wall_time_s=wall,
                   particle_steps_per_s=sim.nf * sim.n_steps / wall, errors=errors,
                   headline_error=c.headline(params, t_end), provenance=provenance())
    metrics.update(sim.summary() if hasattr(sim, "summary") else {})
    write_state(os.path.join(out, "final.npz"), sim)
    write_json(os.path.join(out, "metrics.json"), metrics)
    return metrics
