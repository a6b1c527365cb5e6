"""Stability maps (issue 6, item 2): the bisection's logic against a known threshold, and one
short real search on the dam break through ``consph stability``."""
import json
import math
import os

import pytest

import consph.run.stability as S
from consph.run.cli import main


def _json(path):
    with open(path) as f:
        return json.load(f)


def _fake(threshold, stable_below=True, calls=None):
    """A run_trial stand-in: stable iff value <= threshold (or >= with stable_below False)."""
    def run_trial(case, scheme, resolution, t_end, overrides, out):
        v = overrides.get("c0_factor" if not stable_below else "cfl")
        if calls is not None:
            calls.append(v)
        ok = v <= threshold if stable_below else v >= threshold
        return {"status": "ok" if ok else "failed", "check": "" if ok else "density", "step": None if ok else 7,
                "t": None if ok else 0.01, "particle": None if ok else 3, "detail": "", "n_steps": 100,
                "dt_mean": 1e-3, "dt_max": 2e-3, "wall_s": 0.0}
    return run_trial


def test_cfl_bisection_brackets_a_known_threshold(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(S, "run_trial", _fake(0.3, calls=calls))
    res = S.stability("dam-break", "constrained", resolution=10, runs=7, out=str(tmp_path))["cfl"]
    assert calls[:2] == [1.0, 0.05] and len(calls) == 7
    assert res["stable"] <= 0.3 < res["failing"]
    assert res["failing"] / res["stable"] <= 20.0 ** (1 / 2 ** 5) * (1 + 1e-12)
    assert res["first_failure"]["value"] == res["failing"] and res["first_failure"]["check"] == "density"
    assert not res["bound_only"]
    assert _json(tmp_path / "stability.json")["cfl"]["stable"] == res["stable"]


def test_c0_factor_search_goes_down_to_the_smallest_stable_value(monkeypatch, tmp_path):
    monkeypatch.setattr(S, "run_trial", _fake(4.0, stable_below=False))
    res = S.bisect("dam-break", "wcsph", "c0_factor", 1.0, 10.0, runs=6, out=str(tmp_path))
    assert [t["value"] for t in res["trials"][:2]] == [1.0, 10.0]
    assert res["failing"] < 4.0 <= res["stable"] and res["stable"] / res["failing"] <= 10 ** (1 / 16) * (1 + 1e-12)


def test_stable_at_the_range_end_is_reported_as_a_bound_and_no_stable_value_as_none(monkeypatch, tmp_path):
    monkeypatch.setattr(S, "run_trial", _fake(math.inf))
    res = S.stability("dam-break", "constrained", resolution=10, out=str(tmp_path))
    assert res["cfl"]["stable"] == 1.0 and res["cfl"]["bound_only"] and len(res["cfl"]["trials"]) == 1
    assert "1 (range end)" in S.markdown([res])
    monkeypatch.setattr(S, "run_trial", _fake(0.0))
    res = S.stability("dam-break", "constrained", resolution=10, out=str(tmp_path))
    assert res["cfl"]["stable"] is None and len(res["cfl"]["trials"]) == 2 and "none in" in S.markdown([res])


def test_wcsph_dam_break_search_through_the_cli(tmp_path, capsys):
    # N = 20 to T = 1.75: cfl = 1 fails (density, about step 156 of the acoustic instability), 0.3 holds
    out = str(tmp_path / "st")
    rc = main(["stability", "dam-break", "--scheme", "wcsph", "--resolution", "20", "--t-end", "0.15",
               "--runs", "4", "--cfl-range", "0.3,1", "--no-c0", "--out", out, "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0 and "largest stable cfl" in text
    res = _json(os.path.join(out, "stability.json"))["cfl"]
    assert 0.3 <= res["stable"] < res["failing"] <= 1.0 and len(res["trials"]) == 4
    for t in res["trials"]:                           # each trial's own metrics agree with the verdict
        m = _json(os.path.join(out, "trials", f"cfl_{t['value']:.6g}", "metrics.json"))
        assert m["status"] == t["status"] and m["params"]["cfl"] == pytest.approx(t["value"])
        assert (t["status"] == "ok") == (t["value"] <= res["stable"])
    best = res["stable_trial"]
    assert best["C_ac"] <= 1.1 * best["value"]        # WCSPH: dt <= cfl h / c0 and tau = h / (1.1 c0)
    assert res["first_failure"]["check"] in ("density", "nan", "escaped", "penetration")


@pytest.mark.parametrize("args", [["--cfl-range", "0,1"], ["--cfl-range", "0.5"], ["--runs", "1"],
                                  ["--set", "cfl=2"], ["--scheme", "nope"]])
def test_bad_input_exits_2(args, capsys):
    assert main(["stability", "dam-break", "--resolution", "10", "--quiet"] + args) == 2
    assert "consph: error" in capsys.readouterr().err
