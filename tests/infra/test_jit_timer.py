"""consph.run.jit.CompileTimer: counts real numba compilations, outermost only."""
import itertools

import numpy as np
import pytest
from numba import njit

from consph.run.jit import CompileTimer

_serial = itertools.count()


def _fresh_pair():
    """A new (never compiled, uncached) jitted ``outer`` calling a jitted ``inner``.

    Built by exec under a unique name so each test compiles from scratch, whatever
    ran before in the process.
    """
    k = next(_serial)
    src = (f"def inner_{k}(x):\n"
           f"    return 2.0 * x + {k}\n"
           f"def outer_{k}(a):\n"
           f"    s = 0.0\n"
           f"    for i in range(a.size):\n"
           f"        s += inner_{k}(a[i])\n"
           f"    return s\n")
    ns = {}
    exec(compile(src, f"<jit-timer-{k}>", "exec"), ns)
    inner = njit(cache=False)(ns[f"inner_{k}"])
    ns[f"inner_{k}"] = inner           # outer's globals see the dispatcher
    outer = njit(cache=False)(ns[f"outer_{k}"])
    return outer, inner, k


def test_one_outer_compilation_then_none():
    outer, inner, k = _fresh_pair()
    a = np.arange(4.0)
    with CompileTimer() as jit:
        assert outer(a) == 2.0 * a.sum() + 4 * k
    # inner compiles inside outer's compilation: one outermost event, not two
    assert jit.count == 1
    assert jit.seconds > 0.0
    assert jit.lock_seconds >= jit.seconds
    names = [name for name, _ in jit.functions]
    assert len(names) == 1 and names[0].endswith(f"outer_{k}")
    assert jit.functions[0][1] == jit.seconds
    d = jit.as_dict()
    assert d["n_compilations"] == 1 and d["compile_time_s"] > 0

    # the same function and signature again: nothing to compile
    with CompileTimer() as again:
        outer(a)
    assert again.count == 0 and again.seconds == 0.0 and again.functions == []


def test_outermost_counted_separately_and_stop():
    outer, inner, k = _fresh_pair()
    jit = CompileTimer().start()
    inner(1.0)                 # compiled on its own: an outermost compilation
    outer(np.ones(2))          # reuses inner's float64 overload; compiles outer only
    jit.stop()
    assert jit.count == 2
    assert {n.rsplit(".", 1)[-1] for n, _ in jit.functions} == {f"inner_{k}", f"outer_{k}"}
    assert abs(sum(s for _, s in jit.functions) - jit.seconds) < 1e-9
    # stopped: a new compilation is not seen
    inner(np.int64(1))
    assert jit.count == 2 and not jit.active


def test_disk_cache_load_is_not_a_compilation(tmp_path):
    """numba fires no numba:compile event for a load from its disk cache; the timer counts it as a cache load."""
    import json
    import os
    import subprocess
    import sys

    (tmp_path / "cached_mod.py").write_text(
        "from numba import njit\n"
        "@njit(cache=True)\n"
        "def twice(x):\n"
        "    return 2.0 * x\n")
    probe = ("import json, sys\n"
             "from consph.run.jit import CompileTimer\n"
             "with CompileTimer() as jit:\n"
             "    import cached_mod\n"
             "    assert cached_mod.twice(1.5) == 3.0\n"
             "print(json.dumps(jit.as_dict()))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])

    def run():
        p = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=300)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.strip().splitlines()[-1])

    first, second = run(), run()
    assert first["n_compilations"] == 1 and first["compile_time_s"] > 0
    assert list((tmp_path / "__pycache__").glob("cached_mod.twice-*.nbi")), "numba wrote no cache index"
    assert second["n_compilations"] == 0 and second["compile_time_s"] == 0
    assert second["n_cache_loads"] >= 1 and second["cache_load_time_s"] > 0
    assert second["jit_time_s"] >= second["cache_load_time_s"]


@pytest.mark.slow
def test_solve_time_leaves_the_jit_out(tmp_path):
    """issue 31, item 7: step 1's solve held its compilation (solve_s 12.85 s against a 0.90 s stepping time).  A
    run from a cold cache (a fresh NUMBA_CACHE_DIR, in a subprocess) now sums solve_s within its stepping time."""
    import json
    import os
    import subprocess
    import sys
    out = tmp_path / "run"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    p = subprocess.run([sys.executable, "-m", "consph", "run", "dam-break", "--scheme", "constrained", "--resolution",
                        "8", "--t-end", "0.05", "--out", str(out), "--quiet"], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["compile"]["compile_time_s"] > 1.0                                    # it did compile
    assert m["constraint_solver"]["solve_s"] <= m["stepping_time_s"]
