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
