"""The stabilised formulation (issue 15): A + eps (c L - A), L the compact SPH Laplacian, c = coef / m.

On a periodic lattice A = coef J M^-1 J^T is |G(k)|^2 and vanishes at the Nyquist modes; c L matches
A at small k (its error is O(h^2 k^4)) and is stiff at those modes.  Tests: the two symbols on
lattice modes, positive definiteness apart from the constant mode of a periodic box, and a
constrained run with the stabilised velocity solve that conserves momentum.
"""
import numpy as np
import pytest

from consph.schemes.constrained.constraints import compact_laplacian
from consph.schemes.constrained.solvers import Operator
from consph.schemes.constrained.params import ConstrainedParams
from consph.schemes.constrained.integrator import Constrained
from consph.sph import scene as sc
from consph.sph.neighbours import build

from scenes import periodic_box


def _ops(n=24, stab=0.5):
    s = periodic_box(n)
    pa = s.particles
    x = s.wrapped(pa.x)
    nl = build(x, s.box, s.support)
    coef = 1e-4
    A = Operator(pa.n, s.kernel, s.h, s.dim, nl, pa.m, s.rho0, coef, False, eps_rel=0.0)
    S = Operator(pa.n, s.kernel, s.h, s.dim, nl, pa.m, s.rho0, coef, False, eps_rel=0.0, stab=stab)
    return s, x, A, S


def _rayleigh(op, u):
    return float(u @ op.matvec(u)) / float(u @ u)


def test_compact_laplacian_matches_A_at_small_k_and_is_stiff_at_nyquist():
    s, x, A, S = _ops()
    L = 1.0
    k1 = 2 * np.pi / L                                     # k dx = 0.26 at n = 24
    smooth = np.cos(k1 * x[:, 0]) + np.cos(k1 * x[:, 1])
    ra, rs = _rayleigh(A, smooth), _rayleigh(S, smooth)
    assert ra > 0 and abs(rs / ra - 1.0) < 0.05, (ra, rs)  # the change is O(h^2 k^4): a few % at k dx = 0.26
    i = np.rint(x / s.dx - 0.5).astype(int)
    top = _rayleigh(A, np.cos(0.5 * np.pi * i[:, 0]))         # k dx = pi/2: A near its largest
    for mode in ((1, 0), (0, 1), (1, 1)):                  # the Nyquist (checkerboard) modes
        u = (-1.0) ** (mode[0] * i[:, 0] + mode[1] * i[:, 1])
        ra, rs = _rayleigh(A, u), _rayleigh(S, u)
        assert ra < 1e-12 * top, (mode, ra, top)          # A: null to rounding
        assert rs > 0.1 * top, (mode, rs, top)            # stabilised: as stiff as A's high band


def test_stabilised_operator_is_positive_definite_but_for_the_constant_mode():
    s, x, A, S = _ops(n=10, stab=0.5)
    n = x.shape[0]
    M = np.column_stack([S.matvec(e) for e in np.eye(n)])
    assert np.allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    assert abs(w[0]) < 1e-10 * w[-1]                       # the constant mode of a periodic box
    assert w[1] > 1e-3 * w[-1], w[:4] / w[-1]              # every other mode: positive, well away from 0


def test_stabilised_dense_and_matrix_free_agree():
    from consph.schemes.constrained.constraints import jacobian
    s, x, A, S = _ops(n=8)
    pa = s.particles
    nl = build(x, s.box, s.support)
    J = jacobian(pa.n, s.kernel, s.h, nl, pa.m, s.rho0, s.dim)
    D = S.explicit(J).toarray()
    u = np.random.default_rng(1).standard_normal(pa.n)
    assert np.allclose(D @ u, S.matvec(u), rtol=0, atol=1e-12 * np.abs(D).max() * np.abs(u).max())


def test_stabilised_run_conserves_momentum():
    """A periodic box with a random velocity field: the stabilised velocity solve's impulses are pair forces, so
    the total momentum stays at its initial value."""
    s = periodic_box(12, terms=[sc.Viscosity(1e-3)])
    rng = np.random.default_rng(2)
    s.particles.v[:] = 0.05 * rng.standard_normal(s.particles.v.shape)
    sim = Constrained(s, ConstrainedParams(formulation="stabilised", stab_eps=0.5, dt=2e-3))
    P0 = (sim.m[:, None] * sim.v).sum(axis=0)
    for _ in range(10):
        sim.step(2e-3)
    P = (sim.m[:, None] * sim.v).sum(axis=0)
    assert np.allclose(P, P0, rtol=0, atol=1e-12 * float(np.abs(sim.m[:, None] * sim.v).sum()))
