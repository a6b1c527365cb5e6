"""What a run writes: metrics.json, final.npz, the VTU series; the CLI is thin."""
import json
import os
import xml.etree.ElementTree as ET

import numpy as np

from consph.run.cli import main, parse_value


def test_run_writes_documented_outputs(tmp_path):
    out = str(tmp_path)
    assert main(["run", "poiseuille", "--resolution", "10", "--t-end", "0.05", "--out", out,
                 "--set", "vtk_every=20", "--quiet"]) == 0
    m = json.load(open(os.path.join(out, "metrics.json")))
    for key in ("case", "scheme", "dim", "n_fluid", "n_wall", "n_steps", "dt", "t_end", "wall_time_s",
                "particle_steps_per_s", "errors", "headline_error", "params", "provenance"):
        assert key in m, key
    assert m["headline_error"] in m["errors"] and m["errors"]["L2_vx_rel_t0.02"] > 0
    assert m["params"]["kernel"] == "cubic_spline" and m["params"]["c0"] > 0 and m["params"]["resolution"] == 10
    assert m["provenance"]["numba"] and m["provenance"]["threads"] >= 1
    assert np.isclose(m["particle_steps_per_s"], m["n_fluid"] * m["n_steps"] / m["wall_time_s"])
    d = np.load(os.path.join(out, "final.npz"))
    n = m["n_fluid"] + m["n_wall"]
    assert d["x"].shape == (n, 2) and d["v"].shape == (n, 2) and d["kind"].shape == (n,)
    assert set(np.unique(d["kind"])) == {0, 1} and np.isclose(float(d["t"]), 0.05)
    pvd = ET.parse(os.path.join(out, "vtk", "particles.pvd")).getroot()
    files = [e.get("file") for e in pvd.iter("DataSet")]
    assert len(files) >= 3 and all(os.path.exists(os.path.join(out, "vtk", f)) for f in files)


def test_cases_lists_both_channels(capsys):
    assert main(["cases"]) == 0
    text = capsys.readouterr().out
    assert "poiseuille" in text and "couette" in text


def test_set_values():
    assert parse_value("3") == 3 and parse_value("1e-4") == 1e-4 and parse_value("wendland_c2") == "wendland_c2"
    assert parse_value("[0.01,0.1,0.267]") == [0.01, 0.1, 0.267]


def test_landing_steps_are_never_tiny():
    """The last two steps before an output time share the remainder: none below half the stable dt."""
    from consph.run.simulate import next_dt
    stable = 1.0
    for remaining in (0.3, 1.0, 1.0 + 1e-9, 1.5, 1.999, 2.0, 7.0001):
        t, steps = 0.0, []
        while remaining - t > 1e-12:
            dt = next_dt(stable, remaining - t)
            assert 0.0 < dt <= stable
            steps.append(dt)
            t += dt
        assert np.isclose(t, remaining, rtol=0, atol=1e-12)
        assert min(steps) >= min(remaining, 0.5 * stable) - 1e-12


def test_time_step_collapse_stops_the_run(tmp_path, monkeypatch):
    from consph.errors import RunFailed
    from consph.run.simulate import run_case
    from consph.schemes.wcsph import WCSPH
    orig = WCSPH.stable_dt
    monkeypatch.setattr(WCSPH, "stable_dt", lambda self: orig(self) * 0.1 ** self.n_steps)   # a dt that collapses
    out = str(tmp_path)
    try:
        run_case("poiseuille", resolution=10, t_end=0.05, out=out)
    except RunFailed as exc:
        d = exc.diagnostic
        assert d["check"] == "dt collapse" and d["step"] == 6      # 1e-5 < 1e-4 x the first at the sixth step
    else:
        raise AssertionError("the collapsing time step was not caught")
    m = json.load(open(os.path.join(out, "metrics.json")))
    assert m["status"] == "failed" and m["failure"]["check"] == "dt collapse"


def test_vtu_frames_at_the_output_interval(tmp_path):
    """With vtk_every = 0 the series holds t = 0, the case's row times (thinned to max_frames) and t_end:
    the dam break at N = 8 to T = 0.5 has rows every 0.05 in T, so 11 frames at those times."""
    from consph.cases import CASES
    out = str(tmp_path)
    c = CASES["dam-break"]
    t_end = c.t_of_T(0.5)
    assert main(["run", "dam-break", "--scheme", "wcsph", "--resolution", "8", "--t-end", repr(t_end), "--out", out,
                 "--set", "vtk_every=0", "--quiet"]) == 0
    pvd = ET.parse(os.path.join(out, "vtk", "particles.pvd")).getroot()
    times = [float(e.get("timestep")) for e in pvd.iter("DataSet")]
    rows = c.series_times(c.Params(), t_end)
    assert len(times) == len(rows) == 11 and np.allclose(times, rows)
    few = c.frame_times(c.Params(), c.t_of_T(50.0))         # 1000 rows: thinned, the last kept
    assert len(few) <= c.max_frames and few[-1] == c.series_times(c.Params(), c.t_of_T(50.0))[-1]


def test_vtu_writer_matches_pyevtk(tmp_path):
    """write_points_vtu writes the bytes pyevtk's pointsToVTK writes (the reference writer), and the
    validation reader gets the arrays back."""
    from pyevtk.hl import pointsToVTK
    from consph.run.io import write_points_vtu
    from validation.vtu import read
    rng = np.random.default_rng(3)
    n = 257
    x, v = rng.random((n, 3)), rng.random((n, 3))
    rho, p, kind = rng.random(n), rng.random(n), rng.integers(0, 3, n).astype(np.int32)
    ref = pointsToVTK(str(tmp_path / "ref"), *(np.ascontiguousarray(x[:, d]) for d in range(3)),
                      data={"velocity": tuple(np.ascontiguousarray(v[:, d]) for d in range(3)), "rho": rho, "p": p,
                            "kind": kind})
    ours = write_points_vtu(str(tmp_path / "ours"), x, {"velocity": v, "rho": rho, "p": p, "kind": kind})
    assert open(ours, "rb").read() == open(ref, "rb").read()
    back = read(ours)
    assert np.array_equal(back["points"], x) and np.array_equal(back["velocity"], v)
    assert np.array_equal(back["kind"], kind) and np.array_equal(back["p"], p)


def test_read_series_inverts_write_series(tmp_path):
    """timeseries.csv read back: the columns in order, each value to write_series' 9 significant digits."""
    from consph.run.io import read_series, write_series
    rows = [{"t": 0.0, "p_P1": -46.25, "h_H4": 0.5467}, {"t": 1.0 / 3.0, "p_P1": 1.0e5 / 7.0, "h_H4": 0.0}]
    path = str(tmp_path / "timeseries.csv")
    write_series(path, rows)
    back = read_series(path)
    assert [list(r) for r in back] == [list(r) for r in rows]
    assert all(abs(b[k] - r[k]) <= 1e-8 * max(abs(r[k]), 1.0) for b, r in zip(back, rows) for k in r)


def test_provenance_has_dirty_flag_and_timestamp():
    """issue 31, item 13: provenance says whether the checkout's tracked files differ from its commit, and when."""
    import datetime
    import subprocess
    from consph.run.io import provenance
    p = provenance()
    t = datetime.datetime.fromisoformat(p["timestamp"])
    assert abs((datetime.datetime.now(datetime.timezone.utc) - t).total_seconds()) < 60
    if p["git_commit"]:
        here = os.path.dirname(os.path.abspath(__file__))
        st = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                            text=True)
        assert p["git_dirty"] is bool(st.stdout.strip())
