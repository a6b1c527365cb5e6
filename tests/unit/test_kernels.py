"""Smoothing kernels: normalisation, compact support, derivatives and lattice consistency.

The lattice tolerances were set from measurement (see ``LATTICE_TOL``): the worst
error over a fixed set of evaluation points (one on a lattice site, the others at
seeded random offsets inside a lattice cell) was measured for every kernel, dim 2
and 3 and h / dx = 1.3 and 2.0, and the tolerance is about twice that worst error.
A wrong normalisation constant (e.g. the 2D sigma used in 3D) or a wrong derivative
factor changes these sums by tens of percent and fails them.
"""
import itertools
import math

import numpy as np
import pytest
from scipy import integrate

from consph.errors import ParameterError
from consph.sph.kernels import KERNELS, get_kernel

NAMES = sorted(KERNELS)
DIMS = (1, 2, 3)


def _radial_integral(k, h, dim):
    """int W dV over R^dim for a radial kernel, by quadrature of the radial integral."""
    weight = {1: lambda r: 2.0, 2: lambda r: 2.0 * math.pi * r, 3: lambda r: 4.0 * math.pi * r * r}[dim]
    rmax = k.support * h
    breaks = [q * h for q in (1.0, 2.0, 3.0) if q * h < rmax]
    val, err = integrate.quad(lambda r: weight(r) * float(k.W(r, h, dim)), 0.0, rmax,
                              points=breaks or None, epsabs=1e-13, epsrel=1e-13, limit=200)
    return val, err


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("h", [1.0, 0.013, 2.7])
def test_normalised(name, dim, h):
    k = KERNELS[name]
    val, err = _radial_integral(k, h, dim)
    assert err < 1e-10
    assert abs(val - 1.0) < 1e-8, f"{name} dim {dim} h {h}: int W dV = {val!r}"


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("h", [0.75, 0.7, 0.013])
def test_compact_support(name, dim, h):
    k = KERNELS[name]
    rmax = k.support * h
    beyond = np.concatenate([rmax * (1.0 + np.logspace(-12, 1, 40)), [np.nextafter(rmax, np.inf)]])
    beyond = beyond[beyond / h >= k.support]
    assert beyond.size >= 40
    assert np.all(k.W(beyond, h, dim) == 0.0)
    assert np.all(k.dWdr(beyond, h, dim) == 0.0)
    # at r = support * h: exactly 0 whenever r / h rounds to the support (h = 0.75);
    # otherwise r / h may round just below it (h = 0.7 and the quintic: q = 3 - 4e-16)
    # and W is a rounding residue, ~1e-79 of W(0)
    w0 = float(k.W(0.0, h, dim))
    at_w, at_dw = float(k.W(rmax, h, dim)), float(k.dWdr(rmax, h, dim))
    if h == 0.75:
        assert rmax / h == k.support
    if rmax / h >= k.support:
        assert at_w == 0.0 and at_dw == 0.0
    assert abs(at_w) <= 1e-60 * w0 and abs(at_dw) * h <= 1e-45 * w0
    inside = np.concatenate([[0.0], np.linspace(0.0, rmax, 1001)[1:-1], [rmax * (1.0 - 1e-6)]])
    w = k.W(inside, h, dim)
    assert np.all(w > 0.0)
    # the radial kernels of the registry are non-increasing in r
    assert np.all(np.diff(w) <= 0.0)
    assert np.all(k.dWdr(inside[1:], h, dim) < 0.0)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", DIMS)
def test_array_shapes_and_scaling(name, dim):
    k = KERNELS[name]
    r = np.linspace(0.0, 3.5, 12).reshape(3, 4)
    assert k.W(r, 1.0, dim).shape == (3, 4)
    assert k.dWdr(r, 1.0, dim).shape == (3, 4)
    # W(r, h) = h^-dim W(r / h, 1) and dW/dr(r, h) = h^-(dim+1) dW/dr(r / h, 1)
    h = 0.31
    np.testing.assert_allclose(k.W(h * r, h, dim), k.W(r, 1.0, dim) / h ** dim, rtol=1e-13, atol=0)
    np.testing.assert_allclose(k.dWdr(h * r, h, dim), k.dWdr(r, 1.0, dim) / h ** (dim + 1), rtol=1e-13, atol=0)
    assert float(k.W(0.5, 1.0, dim)) == float(k.W(np.array([0.5]), 1.0, dim)[0])


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", DIMS)
def test_derivative_finite_difference(name, dim):
    k = KERNELS[name]
    h = 0.9
    rmax = k.support * h
    # avoid the piecewise breakpoints q = 1, 2, 3 by an offset irrational in h
    r = np.linspace(0.0, rmax, 203)[1:-1] + 1e-3 * math.sqrt(2.0) * h
    r = r[r < rmax - 1e-3 * h]
    eps = 1e-6 * h
    fd = (k.W(r + eps, h, dim) - k.W(r - eps, h, dim)) / (2.0 * eps)
    dw = k.dWdr(r, h, dim)
    scale = np.abs(dw).max()
    assert np.abs(fd - dw).max() < 1e-7 * scale
    # smooth at the origin: dW/dr(0) = 0, and W is continuous across the breakpoints
    assert float(k.dWdr(0.0, h, dim)) == 0.0
    for q in (1.0, 2.0):
        if q < k.support:
            lo, hi = k.W(q * h * (1 - 1e-12), h, dim), k.W(q * h * (1 + 1e-12), h, dim)
            assert abs(float(lo) - float(hi)) < 1e-9 * float(k.W(0.0, h, dim))


# worst measured error x ~2: (zeroth |sum V W - 1|, first |sum V r W| / dx,
# gradient |sum V grad W| * dx, linear |sum V r (x) grad W + I|), max over dim 2 and 3
LATTICE_TOL = {
    ("cubic_spline", 1.3): (6e-3, 7e-3, 2e-2, 4e-2),
    ("cubic_spline", 2.0): (2e-4, 5e-4, 1e-3, 3e-3),
    ("quintic_spline", 1.3): (3e-4, 3e-4, 7e-4, 2e-3),
    ("quintic_spline", 2.0): (4e-6, 4e-6, 1e-5, 2e-5),
    ("wendland_c2", 1.3): (2.2e-2, 1.2e-2, 7e-2, 6e-2),
    ("wendland_c2", 2.0): (2.5e-3, 6e-4, 8e-3, 4e-3),
    ("wendland_c4", 1.3): (1.8e-2, 8e-3, 6e-2, 5e-2),
    ("wendland_c4", 2.0): (1e-3, 6e-4, 3e-3, 3e-3),
}


def _lattice(dim, dx, reach):
    n = int(math.ceil(reach / dx)) + 2
    g = np.arange(-n, n + 1) * dx
    return np.array(list(itertools.product(g, repeat=dim)))


def _lattice_sums(k, dim, dx, h, xa):
    """Zeroth, first, gradient and linear-gradient sums at point xa over a square lattice."""
    xb = _lattice(dim, dx, k.support * h)
    V = dx ** dim
    rij = xa - xb
    r = np.linalg.norm(rij, axis=1)
    W = k.W(r, h, dim)
    F = np.where(r > 0.0, k.dWdr(r, h, dim) / np.where(r > 0.0, r, 1.0), 0.0)
    grad = F[:, None] * rij                                    # grad_a W_ab
    s0 = V * W.sum()
    s1 = V * (rij * W[:, None]).sum(axis=0)
    sg = V * grad.sum(axis=0)
    M = V * np.einsum("ni,nj->ij", rij, grad)                 # sum V_b (x_a - x_b) (x) grad_a W_ab
    return s0, s1, sg, M


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", (2, 3))
@pytest.mark.parametrize("h_factor", (1.3, 2.0))
def test_lattice_consistency(name, dim, h_factor):
    k = KERNELS[name]
    dx = 0.01
    h = h_factor * dx
    rng = np.random.default_rng(2024)
    points = np.vstack([np.zeros((1, dim)), rng.uniform(0.0, dx, (8, dim))])
    worst = np.zeros(4)
    for xa in points:
        s0, s1, sg, M = _lattice_sums(k, dim, dx, h, xa)
        worst = np.maximum(worst, [abs(s0 - 1.0), np.abs(s1).max() / dx, np.abs(sg).max() * dx,
                                   np.abs(M + np.eye(dim)).max()])
    print(f"{name} dim {dim} h/dx {h_factor}: zeroth {worst[0]:.2e} first {worst[1]:.2e} "
          f"grad {worst[2]:.2e} linear {worst[3]:.2e}")
    tol = LATTICE_TOL[(name, h_factor)]
    for what, err, t in zip(("zeroth", "first", "gradient", "linear-gradient"), worst, tol):
        assert err < t, f"{what} moment {err:.3e} >= {t:.1e}"


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", (2, 3))
def test_lattice_site_symmetry(name, dim):
    """On a lattice site the odd moments vanish by symmetry, to rounding."""
    k = KERNELS[name]
    dx = 1.0
    s0, s1, sg, M = _lattice_sums(k, dim, dx, 1.3 * dx, np.zeros(dim))
    assert np.abs(s1).max() < 1e-12
    assert np.abs(sg).max() < 1e-12
    # M is isotropic on a cubic lattice: diagonal equal, off-diagonal zero
    assert np.abs(M - np.diag(np.diag(M))).max() < 1e-12
    assert np.ptp(np.diag(M)) < 1e-12


def test_lattice_error_decreases_with_h():
    """Zeroth and linear-gradient errors at h = 2 dx are well below those at h = 1.3 dx (cubic, 2D)."""
    k = KERNELS["cubic_spline"]
    xa = np.array([0.37, 0.61])
    s0a, _, _, Ma = _lattice_sums(k, 2, 1.0, 1.3, xa)
    s0b, _, _, Mb = _lattice_sums(k, 2, 1.0, 2.0, xa)
    assert abs(s0b - 1) < 0.5 * abs(s0a - 1)
    assert np.abs(Mb + np.eye(2)).max() < 0.5 * np.abs(Ma + np.eye(2)).max()


def test_unknown_kernel_raises():
    with pytest.raises(ParameterError, match="kernel") as e:
        get_kernel("gaussian")
    assert "gaussian" in str(e.value)
    assert e.value.name == "kernel"


def test_unknown_kernel_in_scene_builder():
    from consph.sph.scene import SceneBuilder
    b = SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0, 0], [1, 1])
    with pytest.raises(ParameterError, match="kernel"):
        b.build(box=([0, 0], [1, 1]), periodic=(True, True), terms=[], h_factor=1.3,
                kernel="no_such_kernel", u_ref=1.0)
