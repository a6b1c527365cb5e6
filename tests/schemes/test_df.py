"""The ``df`` formulation (issue 30; Bender & Koschier 2015, 2017): a divergence solve and a density solve per
step by relaxed Jacobi sweeps on A = (dt^2/2) J M^-1 J^T, stopped on the mean error.

Tests: a step equals its algorithm run with dense matrices (the sweeps, the kicks, both position updates);
few sweeps bound a near-null mode by k omega of its right-hand side (the issue's fact); the constraint
impulses conserve momentum; a still column holds hydrostatic pressure quietly within the formulation's own
compression bound (without wall rows it only carries its weight); the low-neighbour rule scales the peer's count.
"""
import numpy as np
import pytest

from consph.schemes.constrained.base import Constrained
from consph.schemes.constrained.constraints import density, jacobian
from consph.schemes.constrained.df import DF
from consph.schemes.constrained.params import ConstrainedParams
from consph.sph import scene as sc

from scenes import RHO0, G, periodic_box, still_column


def _stirred_box(n=10, seed=2):
    s = periodic_box(n, terms=[sc.Viscosity(1e-3)])
    rng = np.random.default_rng(seed)
    s.particles.v[:] = 0.05 * rng.standard_normal(s.particles.v.shape)
    s.particles.x[:] += 0.02 * s.dx * rng.standard_normal(s.particles.x.shape)
    return s


def _df(s, dt=None, formulation="df", **kw):
    return Constrained.build(s, ConstrainedParams(formulation=formulation, dt=dt, **kw))


def _jacobi(A, b, x, omega, k):
    """k relaxed Jacobi sweeps on A x = b from x (dense, equality rows, the mean removed: fully periodic)."""
    d = np.diag(A)
    n = b.size
    P = np.eye(n) - 1.0 / n
    b = P @ b
    for _ in range(k):
        x = x + omega * (b - P @ (A @ x)) / d
    return x


@pytest.mark.parametrize("formulation", ["df", "df_trapezoidal"])
def test_df_step_is_its_algorithm_dense_oracle(formulation):
    """One step on a stirred, perturbed periodic box (equality rows, the mean mode removed) at a fixed number of
    sweeps (max_sweeps = 3, df_tol = 0: every solve runs them all) against the module docstring's algorithm
    with the dense J: divergence sweeps, the kick, RATES, the density sweeps, the kick, the position update."""
    dt, k = 2e-3, 3
    sim = _df(_stirred_box(), dt, formulation=formulation, df_tol=0.0)
    sim.max_sweeps = k
    update = "trapezoidal" if sim.trapezoidal else "symplectic"
    s, nf = sim.scene, sim.nf
    x0, v0 = sim.x.copy(), sim.v.copy()
    nl = sim.neighbours.update(sim.x)
    J = jacobian(nf, s.kernel, s.h, nl, sim.m, sim.rho0, s.dim).toarray()
    rho = density(nf, s.kernel, s.h, nl, sim.m, s.dim)
    sigma = rho / sim.rho0 - 1.0
    Minv = np.repeat(1.0 / sim.m[:nf], 2)
    A = 0.5 * dt * dt * (J * Minv) @ J.T
    omega = sim.omega
    # the initial multipliers: no pressure, lam = 0 (warm starts 0)
    assert not sim.lam.any() and not sim.lam_div.any()
    lam_v = _jacobi(A, 0.5 * dt * J @ v0.ravel(), np.zeros(nf), omega, k)
    v1 = v0.ravel() - dt * Minv * (J.T @ lam_v)
    f = np.zeros((nf, 2))
    ref = _df(_stirred_box(), dt)
    ref.v[:] = v1.reshape(nf, 2)
    ref.rates(f)                                  # the non-pressure terms at (r^n, v')
    vs = v1 + dt * f.ravel()
    if update == "symplectic":
        lam_d = _jacobi(A, 0.5 * (sigma + dt * J @ vs), np.zeros(nf), omega, k)
    else:
        lam_d = _jacobi(A, sigma + 0.5 * dt * J @ (v1 + vs), np.zeros(nf), omega, k)
    v2 = vs - dt * Minv * (J.T @ lam_d)
    sim.step(dt)
    assert sim.last["div_sweeps"] == k and sim.last["dens_sweeps"] == k
    scale = np.abs(v0).max()
    assert np.abs(sim.v.ravel() - v2).max() <= 1e-9 * scale
    P = np.eye(nf) - 1.0 / nf
    assert np.abs(P @ (sim.lam - sim.lam_div) - P @ lam_d).max() <= 1e-9 * np.abs(lam_d).max()
    assert np.abs(P @ sim.lam_div - P @ lam_v).max() <= 1e-9 * np.abs(lam_v).max()
    step = (sim.x - x0 + 0.5) % 1.0 - 0.5
    want = dt * v2 if update == "symplectic" else 0.5 * dt * (v1 + v2)
    assert np.abs(step.ravel() - want).max() <= 1e-12


def test_few_sweeps_bound_a_near_null_mode():
    """From lam = 0, k sweeps leave the component on an eigenmode mu of D^-1 A at [1 - (1 - omega mu)^k] b_mu / mu
    <= k omega b_mu (b_mu the mode's part of D^-1 b): on the stirred box's operator, the softest modes (smallest
    mu, the checkerboard band) carry at most k omega of their right-hand side, not the full b_mu / mu."""
    dt, omega = 2e-3, 0.5
    sim = _df(_stirred_box(12), dt)
    s, nf = sim.scene, sim.nf
    nl = sim.neighbours.update(sim.x)
    J = jacobian(nf, s.kernel, s.h, nl, sim.m, sim.rho0, s.dim).toarray()
    A = 0.5 * dt * dt * (J * np.repeat(1.0 / sim.m[:nf], 2)) @ J.T
    d = np.diag(A)
    # D^-1 A is similar to the symmetric D^-1/2 A D^-1/2
    S = A / np.sqrt(np.outer(d, d))
    mu, V = np.linalg.eigh(S)
    assert mu.max() * omega <= 2.0                       # the sweeps are stable on every mode
    rng = np.random.default_rng(0)
    b = rng.standard_normal(nf) * d
    x = np.zeros(nf)
    k = 5
    for _ in range(k):
        x = x + omega * (b - A @ x) / d
    # components in the symmetric basis: y = D^1/2 x, c = D^-1/2 b
    y, c = V.T @ (np.sqrt(d) * x), V.T @ (b / np.sqrt(d))
    soft = mu < 1e-2 * mu.max()
    assert soft.sum() >= 1
    assert np.all(np.abs(y[soft]) <= k * omega * np.abs(c[soft]) * (1 + 1e-9))
    assert np.allclose(y, (1.0 - (1.0 - omega * mu) ** k) / mu * c)
    # and the full solve would have put c / mu there: at least 10x more on each soft mode
    assert np.all(np.abs(c[soft] / mu[soft]) >= 10 * np.abs(y[soft]))


def test_df_conserves_momentum():
    """Fully periodic box: both solves' impulses are pair forces; the total momentum stays at its start."""
    sim = _df(_stirred_box(12), 2e-3)
    P0 = (sim.m[:, None] * sim.v).sum(axis=0)
    for _ in range(10):
        sim.step(2e-3)
    P = (sim.m[:, None] * sim.v).sum(axis=0)
    assert sim.df_stats["dens_sweeps"] >= 20
    assert np.allclose(P, P0, rtol=0, atol=1e-12 * float(np.abs(sim.m[:, None] * sim.v).sum()))


class _FluidRows(DF):
    wall_rows = False


def test_still_column_without_wall_rows_carries_its_weight():
    """Without wall rows (DFSPH's boundary term): a 20 x 20 still column to t = 0.5 s keeps its mean compression within
    df's own bound and its mean pressure within 5 % of rho0 g H / 2 (the column's weight over the floor); quiet it
    is not (docs/decisions.md, 'df formulation': row RMS up to 57 % of rho0 g H, speeds 15 % of sqrt(g H))."""
    sim = _FluidRows(still_column(20), ConstrainedParams(formulation="df"))
    assert sim.nc == sim.nf
    while sim.t < 0.5:
        sim.step(sim.stable_dt())
    assert sim.compression()["mean"] <= sim.compression_bound()["mean"]
    assert sim.pressure()[:sim.nf].mean() == pytest.approx(0.5 * RHO0 * G, rel=0.05)


def test_still_column_is_hydrostatic_and_quiet():
    """The default, the walls as unilateral constraint rows: a 20 x 20 still column to t = 0.5 s within df's own
    compression bound; each particle's pressure against rho0 g (H - y) at its own height, row by row within 4 % of rho0 g H (measured 3.4 %: rows alternate, a near-null
    mode of J^T) and 4 % RMS in each row (measured 3.0 %); particle speeds below 2 % of sqrt(g H)."""
    s = still_column(20)
    sim = _df(s)
    nf = sim.nf
    assert sim.nc > nf
    while sim.t < 0.5:
        sim.step(sim.stable_dt())
    assert sim.compression()["mean"] <= sim.compression_bound()["mean"]
    p = sim.pressure()[:nf]
    y = sim.x[:nf, 1]
    rows = np.round(y / s.dx - 0.5).astype(int)
    err = (p - RHO0 * G * (1.0 - y)) / (RHO0 * G)
    for r in range(2, 17):                                    # below the surface's kernel, above the floor's
        e = err[rows == r]
        assert abs(e.mean()) <= 0.04 and e.std() <= 0.04, (r, e.mean(), e.std())
    assert np.abs(sim.v[:nf]).max() <= 0.02 * np.sqrt(G)


def test_min_neighbours_scales_the_peer_count():
    """None: the peer's 7 (2D) or 20 (3D) neighbours for a support of 2 dx, scaled by the support's volume: the
    dam break's cubic spline (support 2.6 dx) 12 in 2D; a number given is taken as it is."""
    sim = _df(still_column(8))
    assert sim.min_neighbours == round(7 * (2.6 / 2.0) ** 2) == 12
    sim = _df(still_column(8))
    sim.min_neighbours_given = 3
    assert sim.resolve_min_neighbours() == 3


def test_lps_compliance_keeps_linear_multipliers_and_is_symmetric():
    """df_lps's E = eps (I - S)^T W (I - S) on the still column's rows: E lam = 0 for a linear lam (the hydrostatic
    field, exactly reproduced by the linear-MLS fit; rows whose fit is a Shepard average excepted), E symmetric
    (x.E y = y.E x) and positive semidefinite on random vectors; a checkerboard lam is not in its null space."""
    from consph.schemes.constrained.df import DFLPS, _lps_apply
    sim = DFLPS(still_column(20), ConstrainedParams(formulation="df_lps"))
    nl = sim.neighbours.update(sim.x)
    sim.solver.summation_density(nl, sim.rho)
    op = sim.solver.operator(nl, 0.5e-6, 0.0, eps=0.0)
    sim._lps_build(nl, op)
    nc = sim.nc
    xs = sim.x[:nc]

    def E(v):
        out = np.zeros(nc)
        _lps_apply(nc, *sim._lps, v, np.empty(nc), out)
        return out
    lin = 2.0 + 3.0 * xs[:, 0] - 5.0 * xs[:, 1]
    eps = sim._lps[-1]
    assert np.abs(E(lin)).max() <= 1e-9 * eps * np.abs(lin).max()
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal(nc), rng.standard_normal(nc)
    assert a @ E(b) == pytest.approx(b @ E(a), rel=1e-10)
    assert a @ E(a) >= 0.0 and b @ E(b) >= 0.0
    fluid = slice(0, sim.nf)
    cb = np.zeros(nc)
    ij = np.round(xs[fluid] / sim.scene.dx - 0.5).astype(int)
    cb[fluid] = (-1.0) ** (ij[:, 0] + ij[:, 1])
    assert cb @ E(cb) >= 0.5 * eps * float(cb @ (sim._lps[4] * cb))
