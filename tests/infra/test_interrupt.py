"""Ctrl-C (SIGINT) or SIGTERM during a run (issue 31, item 4): the run stops at the end of the step it is in, writes
what it measured (metrics.json status "interrupted", timeseries.csv, the last state) and a checkpoint, prints one
line and exits 130; ``consph restart`` continues it to the same end state as an uninterrupted run."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ARGS = ["run", "dam-break", "--scheme", "constrained", "--resolution", "16", "--quiet"]


def _consph(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "consph", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_writes_its_outputs_and_restarts(tmp_path, sig):
    out = tmp_path / "run"
    p = _consph(*ARGS, "--out", str(out))
    steps = out / "steps.csv"
    deadline = time.time() + 120
    while time.time() < deadline and p.poll() is None:       # interrupt after a few steps
        if steps.exists() and len(steps.read_text().splitlines()) > 5:
            break
        time.sleep(0.05)
    assert p.poll() is None, "the run ended before it could be interrupted"
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "interrupted" and m["n_steps"] > 0 and 0 < m["t_reached"] < m["t_end"]
    assert (out / "timeseries.csv").exists() and (out / "interrupted_state.npz").exists()
    assert list((out / "checkpoints").iterdir())
    r = _consph("restart", str(out), "--quiet")
    _, err = r.communicate(timeout=300)
    assert r.returncode == 0, err
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"
    ref = tmp_path / "ref"
    q = _consph(*ARGS, "--out", str(ref))
    q.communicate(timeout=300)
    a, b = np.load(out / "final.npz"), np.load(ref / "final.npz")
    for k in ("x", "v", "rho"):
        assert np.array_equal(a[k], b[k]), k
