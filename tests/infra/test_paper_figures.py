"""Publication figures from a results folder only: a tiny real channel study, a synthetic dam break."""
import csv
import os
import sys

import numpy as np
import pytest

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
sys.path.insert(0, os.path.join(ROOT, "validation"))

import study

from paper_figures import build_all


def _dambreak(results):
    """A synthetic dam-break sweep: two runs whose front follows Z = 1 + T^2 / 2."""
    d = os.path.join(results, "dam-break")
    head = "front_rms_rel_koshizuka_oka_1996_experiment_front"
    os.makedirs(d)
    with open(os.path.join(d, "sweep.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scheme", "resolution", "n_fluid", "n_steps", "wall_time_s", "status", "headline_error",
                    "headline_value"])
        for s, n, wall, e in (("wcsph", 10, 1.0, 0.2), ("wcsph", 20, 3.0, 0.1), ("constrained", 10, 2.0, 0.15)):
            w.writerow([s, n, n * n // 2, 100, wall, "ok", head, e])
            run = os.path.join(d, "runs", f"{s}_N{n}")
            os.makedirs(run)
            T = np.linspace(0.0, 3.5, 71)
            np.savetxt(os.path.join(run, "timeseries.csv"), np.c_[T, 1.0 + T ** 2 / 2], delimiter=",",
                       header="T,Z", comments="")


@pytest.mark.slow
def test_figures_from_results_only(tmp_path):
    results, out = str(tmp_path / "results"), str(tmp_path / "out")
    rc = study.main("poiseuille", ["--schemes", "wcsph", "--resolutions", "8,10", "--t-end", "0.02",
                                   "--set", "vtk_every=0", "--out", os.path.join(results, "poiseuille")],
                    extra=study_profiles)
    assert rc == 0
    table = open(os.path.join(results, "poiseuille", "table.md")).read()
    rows = list(csv.DictReader(open(os.path.join(results, "poiseuille", "sweep.csv"))))
    for r in rows:                                  # the table holds the runs' numbers
        assert f"{float(r['L2_vx_rel_t0.02']):.3e}" in table
    _dambreak(results)
    messages = []
    drawn, skipped = build_all(results, out, log=messages.append)
    for name in ("channel_profiles", "speed_vs_error", "dambreak_histories"):
        for ext in ("pdf", "png"):
            assert os.path.getsize(os.path.join(out, f"{name}.{ext}")) > 1000, name
    # inputs that are missing skip their figure with a message instead of failing
    assert "dambreak_snapshots" in skipped and any("dambreak_snapshots: skipped" in m for m in messages)
    assert set(drawn) | set(skipped) == {"channel_profiles", "convergence", "speed_vs_error",
                                         "dambreak_snapshots", "dambreak_histories"}


def study_profiles(out, rows):
    import channel_profiles
    path = channel_profiles.export(out, rows)
    prof = list(csv.DictReader(open(path)))
    assert {int(r["resolution"]) for r in prof} == {8, 10} and {float(r["t"]) for r in prof} == {0.02}


def test_equal_error_ratio_and_crossing():
    # a: t = 2 e^-1 (slope -1), b: t = e^-2 / 50 (slope -2): equal where 2/e = 1/(50 e^2), e = 0.01
    e = np.array([0.1, 0.03, 0.01, 0.003, 0.001])
    fronts = {"a": study.pareto(2.0 / e, e), "b": study.pareto(1.0 / (50 * e ** 2), e)}
    rows, cross = study.equal_error(fronts, "a", "b", n=5)
    for err, ta, tb, r in rows:
        assert np.isclose(ta, 2.0 / err) and np.isclose(tb, 1.0 / (50 * err ** 2)) and np.isclose(r, 100 * err)
    assert len(cross) == 1 and np.isclose(cross[0], 0.01)
    # a point that is slower and worse than another is not on the front
    assert study.pareto([1.0, 2.0, 3.0], [0.1, 0.2, 0.05]) == [(1.0, 0.1), (3.0, 0.05)]
    assert np.isnan(study.time_at_error(fronts["a"], 1.0))          # outside the front: no extrapolation


def test_build_all_skips_everything_without_results(tmp_path):
    drawn, skipped = build_all(str(tmp_path / "none"), str(tmp_path / "out"), log=lambda m: None)
    assert drawn == {} and len(skipped) == 5
