"""The height probe (consph.analysis.probes.water_height) moves with the surface, not in steps of its
sampling: lift a still 2D column by a fraction of dx and the reading rises by as much."""

from consph.analysis.probes import water_height
from consph.cases import CASES
from consph.schemes import get_scheme


def test_height_probe_follows_the_surface_continuously():
    """Still water H = 0.9 m at N = 12 (dx = 0.075 m) lifted by d = j dx / 7: the reading rises by d within
    0.05 dx (measured at most 0.0006 dx off); counting the dx/4 samples alone moves in steps of dx/4.
    Beyond dx/2 the lifted water leaves a gap at the floor, which the wire reads as dry."""
    c = CASES["hydrostatic"]
    p = c.Params.from_overrides({"ramp_T": 0})
    sim = get_scheme("wcsph").from_case(c.scene(p, 12), p)
    dx, nf = sim.scene.dx, sim.nf
    y0 = sim.x[:nf, 1].copy()
    base = water_height(sim, (1.0, 0.0), 1.0)
    assert abs(base - 0.9) <= 0.25 * dx
    for j in range(1, 4):
        sim.x[:nf, 1] = y0 + j * dx / 7
        assert abs(water_height(sim, (1.0, 0.0), 1.0) - base - j * dx / 7) < 0.05 * dx
    sim.x[:nf, 1] = y0 + 5.0                                               # the water gone: a dry wire
    assert water_height(sim, (1.0, 0.0), 1.0) == 0.0
