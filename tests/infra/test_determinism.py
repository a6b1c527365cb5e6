"""Determinism (issue 6, item 5): the same scene and parameters give the same bits on 1 and 2 threads
and across repeated runs, for both schemes, the CG (Jacobi and Schwarz), MPRGP and OSQP solves included.

The parallel loops gather (each thread writes only its own rows) and every reduction
is serial, so the thread count cannot change a sum's order.  Thread tests need
NUMBA_NUM_THREADS >= 2 (the shared development machine runs the suite with 1) and are
skipped otherwise.
"""
import numba
import numpy as np
import pytest

from consph.cases import get_case
from consph.schemes import get_scheme

SETUPS = {   # case, scheme, resolution, overrides, steps
    "wcsph-poiseuille": ("poiseuille", "wcsph", 10, {}, 12),
    "constrained-cg-poiseuille": ("poiseuille", "constrained", 10, {}, 6),
    "constrained-schwarz-taylorgreen": ("taylor-green", "constrained", 16, {"precond": "schwarz"}, 4),
    "constrained-mprgp-dambreak": ("dam-break", "constrained", 8, {"qp_solver": "mprgp"}, 8),
    "constrained-osqp-dambreak": ("dam-break", "constrained", 4, {"qp_solver": "osqp"}, 1),   # ~2 s a step
}
FIELDS = ("x", "v", "rho", "f", "lam")


def _run(case, scheme, resolution, overrides, steps):
    c = get_case(case)
    p = c.Params.from_overrides(overrides)
    sim = get_scheme(scheme).from_case(c.scene(p, resolution), p)
    for _ in range(steps):
        sim.step(sim.stable_dt())
    return {k: getattr(sim, k).copy() for k in FIELDS if hasattr(sim, k)} | {"p": sim.pressure().copy(),
                                                                          "t": np.array(sim.t)}


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize("name", list(SETUPS))
def test_repeated_runs_agree_bit_for_bit(name):
    a, b = _run(*SETUPS[name]), _run(*SETUPS[name])
    assert np.abs(a["v"]).max() > 0.0                    # the flow moved
    _assert_same(a, b)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs NUMBA_NUM_THREADS >= 2")
@pytest.mark.parametrize("name", list(SETUPS))
def test_one_and_two_threads_agree_bit_for_bit(name):
    old = numba.get_num_threads()
    try:
        out = []
        for t in (1, 2):
            numba.set_num_threads(t)
            out.append(_run(*SETUPS[name]))
    finally:
        numba.set_num_threads(old)
    _assert_same(*out)
