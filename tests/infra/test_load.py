"""consph.load(DIR) reads a run back as it was written (issue 31, item 12)."""
import csv
import json
import os

import numpy as np
import pytest

import consph
from consph.errors import ParameterError
from consph.run.simulate import run_case


def test_load_gives_back_what_the_run_wrote(tmp_path):
    out = str(tmp_path / "run")
    m = run_case("dam-break", scheme="constrained", resolution=10, t_end=0.1, out=out)
    run = consph.load(out)
    assert run.metrics == json.load(open(os.path.join(out, "metrics.json"))) and run.metrics["n_steps"] == m["n_steps"]
    rows = list(csv.DictReader(open(os.path.join(out, "timeseries.csv"))))
    assert len(run.timeseries) == len(rows)
    assert np.array_equal(run.timeseries["Z"], [float(r["Z"]) for r in rows])
    assert len(run.steps) == m["n_steps"]
    assert [t for t, _ in run.frames] == sorted(t for t, _ in run.frames) and len(run.frames) >= 2
    last, state = run.frame(-1), run.state
    final = np.load(os.path.join(out, "final.npz"))
    assert np.array_equal(state["x"], final["x"])
    assert np.array_equal(last["id"], np.arange(len(final["x"]))) and np.array_equal(last["mass"], final["m"])
    assert np.array_equal(last["points"][:, :2], final["x"])         # the last frame is the final state
    with pytest.raises(ParameterError):
        consph.load(str(tmp_path / "nothing"))


def test_advance_lands_a_hand_built_scene_on_t_end(tmp_path):
    """issue 31, item 11: a user's own loop overshot t_end; advance() lands on it and writes the VTU frames."""
    from consph.run.io import VtkSeries
    from consph.run.results import read_series
    from consph.run.simulate import advance
    from consph.cases import get_case
    from consph.schemes import get_scheme
    c = get_case("dam-break")
    p = c.Params().for_scheme("wcsph")
    sim = get_scheme("wcsph").from_case(c.scene(p, 8), p)          # any scene: the case's, built by hand
    frames = VtkSeries(str(tmp_path / "vtk"))
    n = advance(sim, 0.0333, frames=frames, frame_dt=0.01)
    assert sim.t == 0.0333 and n == sim.n_steps > 3
    assert [t for t, _ in read_series(str(tmp_path / "vtk" / "particles.pvd"))] == pytest.approx(
        [0.0, 0.01, 0.02, 0.03, 0.0333], abs=1e-12)
    with pytest.raises(ParameterError):
        advance(sim, 0.02)                                          # behind the scheme's time
