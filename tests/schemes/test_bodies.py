"""Wall bodies with a prescribed motion (consph.sph.motion): the motions, the builder's bodies, and a piston
pushing water in a tank, both schemes: the body follows its motion exactly, and the water keeps its volume
(its mean level rises by the swept area over the tank's length)."""
import math

import numpy as np
import pytest

from consph.errors import ParameterError
from consph.schemes.constrained.base import Constrained
from consph.schemes.constrained.params import ConstrainedParams
from consph.schemes.wcsph import WCSPH, WCSPHParams
from consph.sph import scene as sc
from consph.sph.motion import MOTIONS, Oscillation, Translation
from consph.sph.particles import FLUID, MOVING_WALL, WALL

L, H, G = 1.0, 0.4, 9.81        # tank length and water depth (m); gravity


def test_motions_are_consistent():
    """s' and s'' are the derivatives of s (central differences), s(0) = 0; an oscillation starts at rest."""
    for m in (Oscillation((0.03, 0.0), 0.8), Translation((0.1, -0.2))):
        s0, u0, _ = m.state(0.0)
        assert not s0.any()
        for t in (0.1, 0.37, 1.2):
            e = 1e-5
            (sm, um, _), (_, u, a), (sp, up, _) = m.state(t - e), m.state(t), m.state(t + e)
            assert np.allclose((sp - sm) / (2 * e), u, atol=1e-8) and np.allclose((up - um) / (2 * e), a, atol=1e-6)
    assert not Oscillation((0.03, 0.0), 0.8).state(0.0)[1].any()
    assert sorted(MOTIONS.names()) == ["oscillation", "translation"]
    with pytest.raises(ParameterError, match="motion.period"):
        Oscillation((0.1, 0.0), 0.0)
    with pytest.raises(ParameterError, match="motion.velocity"):
        Translation((np.nan, 0.0))


def _tank(dx, motion, layers=3):
    """Water L x H against a piston (a body of MOVING_WALL particles) at x = 0, a floor and a far wall."""
    t = layers * dx
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0.0, 0.0], [L, H])
    b.add_block([-t, -t], [L + t, 0.0], kind=WALL)                           # floor, under the piston's travel
    b.add_block([L, 0.0], [L + t, 2 * H], kind=WALL)                         # far wall
    b.add_block([-t, 0.0], [0.0, 2 * H], kind=MOVING_WALL, motion=motion)    # the piston
    return b.build(box=([-t - 0.2, -t], [L + t, 2.5 * H]), periodic=(False, False),
                   terms=[sc.Gravity((0.0, -G)), sc.Viscosity(1e-6), sc.ArtificialViscosity(0.1), sc.Walls(),
                          sc.FreeSurface()],
                   h_factor=1.3, kernel="cubic_spline", u_ref=math.sqrt(G * H), pressure="hydrostatic")


def test_builder_records_the_body_and_refuses_what_cannot_move():
    motion = Oscillation((0.05, 0.0), 2.0)
    s = _tank(0.05, motion)
    assert len(s.bodies) == 1
    rows = s.bodies[0].rows
    pa = s.particles
    assert np.all(pa.kind[rows] == MOVING_WALL) and rows.size == np.count_nonzero(pa.kind == MOVING_WALL)
    assert np.all(pa.x[rows, 0] < 0.0) and rows.size == 3 * 16
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    with pytest.raises(ParameterError, match="motion"):
        b.add_block([0, 0], [1, 1], kind=WALL, motion=motion)                # a fixed wall cannot follow it
    with pytest.raises(ParameterError, match="motion"):
        b.add_block([0, 0], [1, 1], kind=MOVING_WALL, v=(1.0, 0.0), motion=motion)
    with pytest.raises(ParameterError, match="motion"):
        b.add_block([0, 0], [1, 1], kind=MOVING_WALL, motion=Oscillation((0.1, 0.0, 0.0), 1.0))
    assert FLUID == 0


def _level(sim, dx, x_lo):
    """Mean water level (m) over the columns from x_lo to the far wall: each column's top particle + dx/2."""
    x = sim.x[:sim.nf]
    cols = np.floor((x[:, 0] - x_lo) / dx).astype(int)
    keep = (cols >= 0) & (x[:, 0] < L)
    top = np.full(cols[keep].max() + 1, -np.inf)
    np.maximum.at(top, cols[keep], x[keep, 1])
    return float(np.mean(top[np.isfinite(top)])) + 0.5 * dx


@pytest.mark.parametrize("scheme", ["wcsph", "constrained"])
def test_piston_pushes_water_and_keeps_its_volume(scheme):
    """A piston strokes s = 0.1 m in 0.6 s (s = a (1 - cos(pi t / 0.6)), at rest at both ends): then it sits
    exactly at x0 + s with the velocity s' = 0, no water has passed it, and the water's mean level is set by
    its volume.  WCSPH keeps the volume: the level L H / (L - s) (measured 0.005 dx below).  The constrained
    scheme's unilateral rows let the surface layer compact into its kernel deficit (sigma <= 0, not = 0), so
    the water loses at most the initial mean deficit of its summation density (-3.0 % here, 8 rows deep):
    the level between L H / (L - s) (1 + mean sigma(0)) and L H / (L - s) (measured 0.10 dx below the second,
    0.17 dx above the first)."""
    dx, a = 0.05, 0.05
    motion, t_end = Oscillation((a, 0.0), 1.2), 0.6
    s = _tank(dx, motion)
    if scheme == "wcsph":
        sim = WCSPH(s, WCSPHParams(c0=10.0 * s.u_ref))
        deficit = 0.0
    else:
        sim = Constrained.build(s, ConstrainedParams())
        deficit = float(np.mean(sim.rho[:sim.nf]) / sim.rho0 - 1.0)           # the summation density at t = 0
        assert -0.05 < deficit < -0.01
    rows = s.bodies[0].rows
    x0 = s.particles.x[rows]
    while sim.t < t_end - 1e-12:
        sim.step(min(sim.stable_dt(), t_end - sim.t))
        face = x0[:, 0].max() + motion.state(sim.t)[0][0]
        assert sim.x[:sim.nf, 0].min() > face                                 # nothing passes the piston
    stroke = motion.state(t_end)[0][0]
    assert stroke == pytest.approx(2 * a)
    assert np.array_equal(sim.x[rows], x0 + np.array([stroke, 0.0]))
    assert np.allclose(sim.v[rows], 0.0, atol=1e-15)
    level, exact = _level(sim, dx, stroke), L * H / (L - stroke)
    assert exact * (1.0 + deficit) - 0.2 * dx < level < exact + 0.2 * dx
    assert level - H > 0.4 * dx                                              # it did rise


def test_a_density_failure_with_moving_walls_names_them():
    """A piston driven into a closed box faster than WCSPH's sound speed can carry: the density check stops
    the run, and its remedy names the moving walls and their speed before the usual advice."""
    from consph.errors import RunFailed
    dx = 0.1
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0.0, 0.0], [1.0, 0.5])
    b.add_wall_box([-0.3, 0.0], [1.0, 0.5], layers=3, open_top=False)
    b.add_block([-0.3, 0.0], [0.0, 0.5], kind=MOVING_WALL, motion=Translation((2.0, 0.0)))
    s = b.build(box=([-0.6, -0.3], [1.3, 0.8]), periodic=(False, False), terms=[sc.Viscosity(1e-3), sc.Walls()],
                h_factor=1.3, kernel="cubic_spline", u_ref=1.0)
    sim = WCSPH(s, WCSPHParams(c0=5.0))
    with pytest.raises(RunFailed, match="density") as e:
        while sim.t < 0.3:
            sim.step(sim.stable_dt())
    assert "walls move (up to 2 m/s)" in str(e.value)
