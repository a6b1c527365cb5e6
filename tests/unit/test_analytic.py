"""The analytic solutions: t = 0 and t -> infinity limits, boundary values."""
import numpy as np

from consph.analysis import analytic

L, NU, F, V0 = 1e-3, 1e-6, 2e-4, 2.5e-5


def test_poiseuille_limits():
    y = np.linspace(0.0, L, 41)
    assert np.max(np.abs(analytic.poiseuille(y, 0.0, F, L, NU))) < 1e-4 * F * L ** 2 / (8 * NU)
    steady = F / (2 * NU) * y * (L - y)
    assert np.allclose(analytic.poiseuille(y, 1e3, F, L, NU), steady, rtol=0, atol=1e-15)
    assert np.isclose(steady.max(), 2.5e-5)


def test_poiseuille_monotone_in_time_and_zero_at_walls():
    t = np.array([0.01, 0.1, 0.5, 2.0])
    mid = [analytic.poiseuille(np.array([L / 2]), ti, F, L, NU)[0] for ti in t]
    assert np.all(np.diff(mid) > 0)
    assert np.allclose(analytic.poiseuille(np.array([0.0, L]), 0.3, F, L, NU), 0.0, atol=1e-20)


def test_couette_limits():
    y = np.linspace(0.0, 0.95 * L, 40)
    assert np.max(np.abs(analytic.couette(y, 0.0, V0, L, NU, n_terms=4000))) < 0.02 * V0
    assert np.allclose(analytic.couette(y, 1e3, V0, L, NU), V0 * y / L, atol=1e-18)
    assert np.isclose(analytic.couette(np.array([L]), 0.05, V0, L, NU)[0], V0)


def test_taylor_green_decay():
    x = np.random.default_rng(0).random((50, 2))
    u0 = analytic.taylor_green(x, 0.0, 1.0, 100.0)
    u1 = analytic.taylor_green(x, 1.0, 1.0, 100.0)
    assert np.allclose(u1, u0 * np.exp(-8 * np.pi ** 2 / 100.0))
    # divergence-free: central differences
    e = 1e-6
    dudx = (analytic.taylor_green(x + [e, 0], 0.0, 1, 100)[:, 0] - analytic.taylor_green(x - [e, 0], 0.0, 1, 100)[:, 0]) / (2 * e)
    dvdy = (analytic.taylor_green(x + [0, e], 0.0, 1, 100)[:, 1] - analytic.taylor_green(x - [0, e], 0.0, 1, 100)[:, 1]) / (2 * e)
    assert np.max(np.abs(dudx + dvdy)) < 1e-6
