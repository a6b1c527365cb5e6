"""Checkpoint / restart (issue 6, item 4): a restarted run ends in the uninterrupted run's state, bit for bit.

Short coarse runs: Poiseuille at N = 10 (WCSPH; constrained with CG), the dam break at
N = 8 (constrained, unilateral QP through MPRGP and OSQP).  A "kill" is a copy of the
finished run with its newest checkpoints removed, a real SIGKILL of a ``consph run``
process, and a checkpoint write interrupted half-way.
"""
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from consph.run import checkpoint
from consph.run.cli import main
from consph.errors import ParameterError, RunFailed
from consph.run.simulate import restart_case, run_case
from consph.schemes import get_scheme
from consph.cases import get_case

RUNS = {   # run_case arguments; checkpoint interval K; whether to also extend t_end on restart
    "wcsph": (dict(case="poiseuille", scheme="wcsph", resolution=10, t_end=0.05, overrides={"vtk_every": 8}), 7, True),
    "constrained-cg": (dict(case="poiseuille", scheme="constrained", resolution=10, t_end=0.05,
                            overrides={"vtk_every": 8}), 2, True),
    "mprgp": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                   overrides={"qp_solver": "mprgp", "vtk_every": 8}), 7, True),
    # rows re-sorted by cell at every rebuild (issue 14): a restart across re-sorts is bit for bit too
    "wcsph-sorted": (dict(case="dam-break", scheme="wcsph", resolution=8, t_end=0.1,
                          overrides={"order": "cell", "vtk_every": 50}), 60, True),
    "mprgp-sorted": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                          overrides={"qp_solver": "mprgp", "order": "cell", "vtk_every": 8}), 7, True),
    # the SPOOK formulation (issue 15), also across re-sorts
    "spook": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                   overrides={"formulation": "spook", "vtk_every": 8}), 7, True),
    "spook-sorted": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                          overrides={"formulation": "spook", "order": "cell", "vtk_every": 8}), 7, True),
    # the df formulation (issue 30): both solves' warm starts are state, also across re-sorts; the trapezoidal update
    "df-sorted": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                       overrides={"formulation": "df", "order": "cell", "vtk_every": 8}), 7, True),
    "df-trapezoidal": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                            overrides={"formulation": "df_trapezoidal", "vtk_every": 8}), 7, True),
    "df-lps": (dict(case="dam-break", scheme="constrained", resolution=8, t_end=0.1,
                    overrides={"formulation": "df_lps", "vtk_every": 8}), 7, True),
    # a piston (a body with a prescribed motion, issue 16): its phase is the time, restored with it
    "wavemaker": (dict(case="wavemaker", scheme="wcsph", resolution=4, t_end=0.3, overrides={"vtk_every": 50}),
                  60, True),
    "wavemaker-constrained": (dict(case="wavemaker", scheme="constrained", resolution=4, t_end=0.3,
                                   overrides={"vtk_every": 8}), 7, True),
    # spook reads the bodies' wall accelerations at the start of its step: the restore puts them at the restored time
    "wavemaker-spook": (dict(case="wavemaker", scheme="constrained", resolution=4, t_end=0.3,
                             overrides={"formulation": "spook", "vtk_every": 8}), 7, True),
    # OSQP: about 2 s per step here (its velocity QP runs to max_iter), so two steps at N = 4
    "osqp": (dict(case="dam-break", scheme="constrained", resolution=4, t_end=get_case("dam-break").t_of_T(0.1),
                  overrides={"qp_solver": "osqp"}), 1, False),
}


def _final(d):
    with np.load(os.path.join(d, "final.npz")) as z:
        return {k: z[k] for k in z.files}


def _same_outputs(a, b):
    fa, fb = _final(a), _final(b)
    assert fa.keys() == fb.keys()
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k
    ma, mb = (json.load(open(os.path.join(d, "metrics.json"))) for d in (a, b))
    assert ma["status"] == mb["status"] == "ok"
    for key in ("n_steps", "dt", "errors", "headline_error"):
        assert ma[key] == mb[key], key
    for name in ("timeseries.csv",):
        pa, pb = os.path.join(a, name), os.path.join(b, name)
        assert os.path.exists(pa) == os.path.exists(pb)
        if os.path.exists(pa):
            assert open(pa).read() == open(pb).read()
    sa, sb = os.path.join(a, "steps.csv"), os.path.join(b, "steps.csv")
    if os.path.exists(sa):
        ra, rb = (list(csv.DictReader(open(p))) for p in (sa, sb))
        assert len(ra) == len(rb) == ma["n_steps"]
        for x, y in zip(ra, rb):
            x.pop("solve_s"), y.pop("solve_s")
            assert x == y
    va, vb = (sorted(os.listdir(os.path.join(d, "vtk"))) for d in (a, b))
    assert va == vb


@pytest.mark.parametrize("name", list(RUNS))
def test_restart_matches_uninterrupted_run(tmp_path, name):
    spec, every, extend = RUNS[name]
    a = str(tmp_path / "a")
    m = run_case(**spec, out=a, checkpoint_every=every)
    files = checkpoint.available(a)
    assert len(files) == checkpoint.KEEP and m["n_steps"] >= 2
    assert files[0].endswith(f"{m['n_steps']:09d}.npz")          # the final checkpoint
    # killed after the step of the older checkpoint: later outputs are stale or missing
    b = str(tmp_path / "b")
    shutil.copytree(a, b)
    os.remove(os.path.join(b, "checkpoints", os.path.basename(files[0])))
    os.remove(os.path.join(b, "final.npz"))
    os.remove(os.path.join(b, "metrics.json"))
    mb = restart_case(b)
    assert mb["restarted_from"]["step"] == every * ((m["n_steps"] - 1) // every) < m["n_steps"]
    _same_outputs(a, b)
    if extend:   # into another directory, from the final checkpoint, with a longer t_end than the first run
        c = str(tmp_path / "c")
        mc = restart_case(a, out=c, t_end=spec["t_end"] * 1.2)
        assert mc["t_end"] == spec["t_end"] * 1.2 and mc["n_steps"] > m["n_steps"]
        assert mc["restarted_from"]["step"] == m["n_steps"]
        assert set(os.listdir(os.path.join(a, "vtk"))) < set(os.listdir(os.path.join(c, "vtk")))


def test_restart_after_sigkill(tmp_path):
    """A real kill at an arbitrary moment (possibly inside a checkpoint write), then ``consph restart``."""
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    args = ["dam-break", "--resolution", "8", "--t-end", "0.2", "--checkpoint-every", "2", "--quiet"]
    assert main(["run", *args, "--out", a]) == 0
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    proc = subprocess.Popen([sys.executable, "-m", "consph.run.cli", "run", *args, "--out", b], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and len(checkpoint.available(b)) < 2 and proc.poll() is None:
        time.sleep(0.01)
    time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert main(["restart", b, "--quiet"]) == 0
    _same_outputs(a, b)


def test_killed_checkpoint_write_keeps_the_previous(tmp_path):
    spec = RUNS["mprgp"][0]
    c = get_case(spec["case"])
    p = c.Params.from_overrides(spec["overrides"])
    sim = get_scheme("constrained").from_case(c.scene(p, 8), p)
    d = str(tmp_path)
    sim.step(sim.stable_dt())
    x1, lam1 = sim.x.copy(), sim.lam.copy()
    good = checkpoint.write(d, *_ck(sim))
    sim.step(sim.stable_dt())
    with pytest.raises(KeyboardInterrupt):                         # killed half-way through the next write
        checkpoint.write(d, *_ck(sim), _fail_after=5000)
    assert checkpoint.available(d) == [good]                      # the half-written file never got a name
    arrays, meta, path = checkpoint.latest(d)
    assert path == good and meta["sim"]["n_steps"] == 1
    # the previous checkpoint restarts exactly: restored state, then the same next step as the first run
    sim2 = get_scheme("constrained").from_case(c.scene(p, 8), p)
    checkpoint.restore(sim2, arrays, meta["sim"])
    assert np.array_equal(sim2.x, x1) and np.array_equal(sim2.lam, lam1) and sim2.n_steps == 1
    sim2.step(sim2.stable_dt())
    assert np.array_equal(sim2.x, sim.x) and np.array_equal(sim2.v, sim.v) and np.array_equal(sim2.lam, sim.lam)
    # a newest file damaged after its rename (disk error, copy cut short) is detected; the previous one is used
    bad = checkpoint.write(d, *_ck(sim))
    with open(bad, "r+b") as fh:
        fh.truncate(os.path.getsize(bad) // 2)
    with pytest.raises(checkpoint.CheckpointError):
        checkpoint.load(bad)
    assert checkpoint.latest(d)[2] == good
    raw = bytearray(open(good, "rb").read())                      # one flipped byte inside the x member
    raw[raw.index(b"sim__x") + 400] ^= 0xFF
    open(good, "wb").write(bytes(raw))
    with pytest.raises(checkpoint.CheckpointError):
        checkpoint.load(good)
    with pytest.raises(ParameterError):                           # nothing intact left: a clear error
        checkpoint.latest(d)


def _ck(sim):
    arrays, header = checkpoint.capture(sim)
    return arrays, dict(n_steps=sim.n_steps, sim=header)


def test_every_array_attribute_is_saved_or_declared(tmp_path):
    """A new or renamed state array of a scheme (or of a component such as its constraint solver) must be
    named in its STATE or SCRATCH (consph.schemes.base.Scheme): checkpoints save exactly the state."""
    for spec in (RUNS["wcsph"][0], RUNS["mprgp"][0]):
        c = get_case(spec["case"])
        p = c.Params.from_overrides(spec["overrides"])
        sim = get_scheme(spec["scheme"]).from_case(c.scene(p, spec["resolution"]), p)
        sim.step(sim.stable_dt())
        state = set(sim.state())                     # raises AttributeError for a STATE name that is gone
        for prefix, owner in sim.state_owners():
            arrays = {prefix + k for k, v in vars(owner).items() if isinstance(v, np.ndarray)}
            known = state | {prefix + n for n in type(owner).SCRATCH}
            assert arrays <= known, arrays - known


def test_restart_of_a_failed_run(tmp_path):
    """A run that blew up restarts from its last good checkpoint: it fails again at the same step, or ends
    normally with a t_end before the failure."""
    out = str(tmp_path / "a")
    kw = dict(case="dam-break", scheme="wcsph", resolution=8, t_end=0.1, overrides={"rho_err_bound": 0.0095})
    with pytest.raises(RunFailed) as first:
        run_case(**kw, out=out, checkpoint_every=10)
    step = first.value.diagnostic["step"]
    assert step > 10 and checkpoint.available(out)   # measured: step 52
    with pytest.raises(RunFailed) as again:
        restart_case(out)
    assert again.value.diagnostic == first.value.diagnostic
    _, meta, _ = checkpoint.latest(out)
    t_ck = meta["sim"]["t"]
    m = restart_case(out, t_end=t_ck * 1.0000001, out=str(tmp_path / "b"))
    assert m["status"] == "ok"
    with pytest.raises(ParameterError):
        restart_case(out, t_end=0.5 * t_ck)


def test_restart_needs_a_checkpoint(tmp_path):
    assert main(["restart", str(tmp_path), "--quiet"]) == 2
    assert main(["run", "poiseuille", "--resolution", "10", "--t-end", "0.01", "--out", str(tmp_path),
                 "--checkpoint-every", "-1", "--quiet"]) == 2
