"""Monaghan's (1994) boundary force (consph.sph.terms.WallRepulsion): the pair function, and a thin film
falling onto a floor, which sinks into Adami's walls without it."""
import numpy as np
import pytest

from consph.errors import ParameterError
from consph.schemes.wcsph import WCSPH, WCSPHParams
from consph.sph import scene as sc
from consph.sph.pairs import boundary_force
from consph.sph.particles import FLUID, WALL, lattice


def test_boundary_force_is_a_repulsion_inside_r0_only():
    """Zero at and beyond r0, positive (repulsive along r_ab) inside, growing as (r0 / r)^12 / r^2."""
    D, r0 = 2.0, 0.1
    assert boundary_force(r0, 1 / r0, D, r0) == 0.0 and boundary_force(1.5 * r0, 1 / (1.5 * r0), D, r0) == 0.0
    f = [boundary_force(q * r0, 1 / (q * r0), D, r0) for q in (0.95, 0.8, 0.5)]
    assert 0.0 < f[0] < f[1] < f[2]
    assert f[2] == pytest.approx(D * (2.0 ** 12 - 2.0 ** 4) / (0.5 * r0) ** 2)


def _film(repulsion):
    """Two rows of water 0.4 m long on a floor, stretching along it (1 to 5 m/s) and falling onto it at
    0.5 m/s: a splash's film, whose pressure falls below zero as it thins."""
    dx = 0.02
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    x = lattice([0.2, 0.0], [0.6, 2 * dx], dx)
    v = np.zeros_like(x)
    v[:, 0] = 1.0 + 4.0 * (x[:, 0] - 0.2) / 0.4
    v[:, 1] = -0.5
    b.add_particles(x, kind=FLUID, v=v)
    b.add_block([-0.06, -0.06], [3.0, 0.0], kind=WALL)
    terms = [sc.Gravity((0.0, -9.81)), sc.Viscosity(1e-6), sc.ArtificialViscosity(0.02),
             sc.DensityDiffusion(0.1, "antuono"), sc.Walls(), sc.FreeSurface()]
    if repulsion:
        terms.append(sc.WallRepulsion(5.0 * 9.81 * 0.3, dx))
    s = b.build(box=([-0.1, -0.1], [3.1, 1.0]), periodic=(False, False), terms=terms, h_factor=1.3,
                kernel="cubic_spline", u_ref=2.0)
    return WCSPH(s, WCSPHParams(c0=20.0, rho_err_bound=1.0)), dx


def test_a_film_stays_above_the_floor_with_the_boundary_force():
    """Adami's walls extrapolate the film's tension, and its centres sink below the floor face y = 0
    (measured 0.41 dx below by t = 0.4 s, 0.09 dx from the first wall row); with D = 5 g (0.3 m) and
    r0 = dx none comes closer than 0.2 dx above the face (measured 0.21 dx)."""
    lowest = {}
    for rep in (False, True):
        sim, dx = _film(rep)
        low = 1.0
        while sim.t < 0.4:
            sim.step(sim.stable_dt())
            low = min(low, float(sim.x[:sim.nf, 1].min()))
        lowest[rep] = low / dx
    assert lowest[False] < -0.3
    assert lowest[True] > 0.15


def test_the_term_needs_walls_and_checks_its_parameters():
    with pytest.raises(ParameterError, match="wall_repulsion.D"):
        sc.WallRepulsion(0.0, 0.1)
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0, 0], [1, 1])
    with pytest.raises(ParameterError, match="WallRepulsion"):
        b.build(box=([0, 0], [1, 1]), periodic=(True, True), terms=[sc.WallRepulsion(1.0, 0.1)], h_factor=1.3,
                kernel="cubic_spline", u_ref=1.0)
    assert np.isfinite(boundary_force(1e-3, 1e3, 1.0, 0.1))
