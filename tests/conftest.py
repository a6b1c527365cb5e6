"""Shared small scenes for the tests (kept tiny: the suite runs from a cold numba cache)."""
import numpy as np
import pytest

from consph.sph import scene as sc


def periodic_box(n=12, dim=2, L=1.0, terms=(), kernel="cubic_spline", h_factor=1.3, u_ref=1.0):
    """n^dim fluid particles filling a fully periodic box of side L (m)."""
    dx = L / n
    b = sc.SceneBuilder(dim=dim, dx=dx, rho0=1000.0)
    b.add_block([0.0] * dim, [L] * dim)
    return b.build(box=([0.0] * dim, [L] * dim), periodic=(True,) * dim, terms=list(terms),
                   h_factor=h_factor, kernel=kernel, u_ref=u_ref)


@pytest.fixture
def rng():
    return np.random.default_rng(2024)
