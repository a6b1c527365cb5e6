"""Sweeps end to end: CSV and figures hold the runs' numbers; an interrupted sweep resumes."""
import json
import os

import numpy as np
import pytest

from consph.run.cli import main
from consph.errors import ParameterError, RunFailed
from consph.run.sweep import read_csv, run_dir, run_sweep
from consph.analysis.figures import draw_all, fit_power


def test_two_point_sweep_writes_csv_and_figures(tmp_path):
    out = str(tmp_path / "sw")
    rc = main(["sweep", "poiseuille", "--schemes", "wcsph", "--resolutions", "8,10", "--t-end", "0.02",
               "--sweep", "cfl=0.2", "--set", "vtk_every=0", "--out", out])
    assert rc == 0
    rows = read_csv(os.path.join(out, "sweep.csv"))
    assert [int(r["resolution"]) for r in rows] == [8, 10]
    for r in rows:
        m = json.load(open(os.path.join(run_dir(out, {"scheme": "wcsph", "resolution": int(r["resolution"]),
                                                       "cfl": 0.2}), "metrics.json")))
        assert float(r["wall_time_s"]) == m["wall_time_s"] and int(r["n_steps"]) == m["n_steps"]
        assert float(r["headline_value"]) == m["errors"][m["headline_error"]] and float(r["peak_memory_mb"]) > 10
        # CPU time of the run's span: positive, at most threads x its wall time
        assert 0.0 < float(r["cpu_time_s"]) <= m["provenance"]["threads"] * m["wall_time_s"] * 1.05 + 0.05
        assert m["params"]["cfl"] == 0.2
    for f in ("pareto.png", "convergence.png", "cost.png"):
        assert os.path.getsize(os.path.join(out, f)) > 1000
    # the figures' fitted exponents are those of the CSV's numbers
    fits = draw_all(out, rows, "poiseuille")
    n = [float(r["resolution"]) for r in rows]
    assert np.isclose(fits["order_wcsph"], -fit_power(n, [float(r["headline_value"]) for r in rows])[0])
    # the cost is the run time, numba's compilation and cache loads left out (issue 31, item 7)
    for r in rows:
        m = json.load(open(os.path.join(run_dir(out, {"scheme": "wcsph", "resolution": int(r["resolution"]),
                                                       "cfl": 0.2}), "metrics.json")))
        assert float(r["run_time_s"]) == m["wall_time_s"] - m["compile"]["jit_time_s"]
    per_step = [float(r["run_time_s"]) / float(r["n_steps"]) for r in rows]
    assert np.isclose(fits["step_time_exponent_wcsph"], fit_power([float(r["n_fluid"]) for r in rows], per_step)[0])


@pytest.mark.slow
def test_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path):
    out = str(tmp_path / "sw")
    args = ["sweep", "couette", "--resolutions", "8,10", "--t-end", "0.01", "--set", "vtk_every=0", "--out", out]
    assert main(args) == 0
    done = os.path.join(run_dir(out, {"scheme": "wcsph", "resolution": 8}), "metrics.json")
    lost = os.path.join(run_dir(out, {"scheme": "wcsph", "resolution": 10}), "metrics.json")
    stamp = os.path.getmtime(done)
    os.remove(lost)                       # as if the sweep had been killed during the second run
    assert main(args) == 0
    assert os.path.getmtime(done) == stamp and os.path.exists(lost)
    assert len(read_csv(os.path.join(out, "sweep.csv"))) == 2


def test_fit_power_recovers_exponent():
    x = np.array([10.0, 20.0, 40.0, 80.0])
    k, c = fit_power(x, 3.0 * x ** -1.7)
    assert np.isclose(k, -1.7) and np.isclose(c, 3.0)


def _raise_parameter_error():
    raise ParameterError("cfl", 2.0, "> 0 and <= 1")


def test_errors_cross_process_boundaries():
    """ParameterError and RunFailed pickle with their fields (a sweep's workers, Dask and MPI send them back)."""
    import pickle
    from concurrent.futures import ProcessPoolExecutor
    e = pickle.loads(pickle.dumps(ParameterError("cfl", 2.0, "<= 1")))
    assert (e.name, e.value, e.allowed, str(e)) == ("cfl", 2.0, "<= 1", str(ParameterError("cfl", 2.0, "<= 1")))
    r = RunFailed("density", 3, 0.5, 7, "rho 1.2", "reduce cfl")
    back = pickle.loads(pickle.dumps(r))
    assert back.diagnostic == r.diagnostic and str(back) == str(r)
    with ProcessPoolExecutor(max_workers=1) as ex:
        with pytest.raises(ParameterError) as info:
            ex.submit(_raise_parameter_error).result()
    assert info.value.name == "cfl"


@pytest.mark.parametrize("kw,name", [(dict(schemes=["wcsph", "foo"], resolutions=[8]), "scheme"),
                                     (dict(schemes=["wcsph"], resolutions=[8], sweeps={"cfl": [0.1, 2.0]}), "cfl"),
                                     (dict(schemes=["wcsph"], resolutions=[8], fixed={"formulation": "bar"}),
                                      "formulation")])
def test_a_bad_grid_point_refuses_the_sweep_before_any_run(tmp_path, kw, name):
    out = tmp_path / "sweep"
    with pytest.raises(ParameterError) as info:
        run_sweep("dam-break", out=str(out), **kw)
    assert info.value.name == name and not out.exists()
