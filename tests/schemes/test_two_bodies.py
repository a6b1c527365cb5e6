"""Two separate bodies of water (a drop above a pool, two drops side by side) with the constrained
scheme: the rest density is that of a full kernel support, and every formulation steps.

Before the fix the constraint's rest density was read at the fluid particle deepest inside the
fluid's bounding box, which with two bodies sits beside the gap (580.5 kg/m^3 against 999.95 for
one body) and every formulation failed at step 1 (max residual 0.704).
"""
import numpy as np
import pytest

from consph.schemes.constrained.constraints import density, reference_density
from consph.schemes.constrained.base import Constrained
from consph.schemes.constrained.params import FORMULATIONS, ConstrainedParams
from consph.sph.kernels import KERNELS
from consph.sph.neighbours import VerletList

from scenes import still_column, two_bodies


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kernel, h_factor", [("cubic_spline", 1.3), ("wendland_c2", 2.0)])
def test_lattice_sum_is_the_density_of_an_interior_particle(dim, kernel, h_factor):
    """Oracle: the summation density at the centre of a lattice block (brute force over the block)."""
    n, dx = 9 if dim == 3 else 15, 0.1
    x = (np.stack(np.meshgrid(*([np.arange(n)] * dim), indexing="ij"), -1).reshape(-1, dim) + 0.5) * dx
    k = KERNELS[kernel]
    h = h_factor * dx
    centre = x[np.argmin(np.sum((x - 0.5 * n * dx) ** 2, axis=1))]
    brute = float(np.sum(k.W(np.linalg.norm(x - centre, axis=1), h, dim))) * dx ** dim
    assert k.lattice_sum(dx, h, dim) == pytest.approx(brute, rel=1e-13)
    assert abs(k.lattice_sum(dx, h, dim) - 1.0) < 0.01              # the partition of unity, to its error


@pytest.mark.parametrize("layout", ["drop-pool", "side-by-side"])
def test_rest_density_is_a_full_support(layout):
    s = two_bodies(24, layout)
    nl = VerletList(s.box, s.support, 0.3 * s.support).update(s.wrapped(s.particles.x))
    m = s.particles.m
    rho0 = reference_density(s, nl, m)
    full = s.rho0 * s.kernel.lattice_sum(s.dx, s.h, s.dim)
    assert rho0 == pytest.approx(full, rel=1e-12)
    # the bounding box's deepest particle is short of neighbours: the rule the fix replaces read it
    rho = density(s.particles.n_fluid, s.kernel, s.h, nl, m, s.dim)
    assert rho.min() < 0.7 * full


def test_one_body_rest_density_is_its_deepest_particle_unchanged():
    s = still_column(12)
    nl = VerletList(s.box, s.support, 0.3 * s.support).update(s.wrapped(s.particles.x))
    rho = density(s.particles.n_fluid, s.kernel, s.h, nl, s.particles.m, s.dim)
    x = s.particles.x[:s.particles.n_fluid]
    # the column's centre (6 x 6 columns: the lexicographically smallest of the four central particles)
    centre = np.nonzero(np.all(np.isclose(x, [5.5 / 12, 5.5 / 12]), axis=1))[0][0]
    assert reference_density(s, nl, s.particles.m) == rho[centre]


@pytest.mark.parametrize("formulation", FORMULATIONS.names())
@pytest.mark.parametrize("layout", ["drop-pool", "side-by-side"])
def test_two_bodies_step_with_every_formulation(layout, formulation):
    sim = Constrained.build(two_bodies(24, layout), ConstrainedParams(formulation=formulation))
    nf = sim.nf
    y0 = sim.x[:nf, 1].copy()
    for _ in range(15):
        sim.step(sim.stable_dt())
    # each formulation within its own compression bound (Constrained.compression_bound)
    comp = sim.compression()
    for measure, bound in sim.compression_bound().items():
        assert comp[measure] <= bound, (formulation, measure, comp[measure], bound)
    if formulation == "projection":
        assert sim.solver.stats["max_residual"] <= sim.params.tol
    # the drops fall freely (their particles' constraint impulses are internal: momentum -m g t), the pool
    # stays put
    assert np.all(np.isfinite(sim.x)) and sim.t > 0.05
    drop = y0 > 0.34 if layout == "drop-pool" else np.ones(nf, dtype=bool)
    assert np.mean(sim.v[:nf, 1][drop]) == pytest.approx(-9.81 * sim.t, rel=1e-9)
    assert np.all(sim.x[:nf, 1][drop] < y0[drop])
    if layout == "drop-pool":
        assert np.abs(sim.x[:nf, 1][~drop] - y0[~drop]).max() < 0.5 * sim.scene.dx      # (no initial pressure: it settles)


@pytest.mark.parametrize("formulation", FORMULATIONS.names())
def test_drop_falls_into_the_pool(formulation):
    """Through the impact (the drop meets the pool at t ~ 0.2 s): the constraint holds (projection: max
    |sigma| <= tol after every solve), nothing leaves the tank, and the drop ends in the pool."""
    s = two_bodies(24, "drop-pool")
    sim = Constrained.build(s, ConstrainedParams(formulation=formulation))
    nf, dx = sim.nf, s.dx
    drop = sim.x[:nf, 1] > 0.34
    while sim.t < 0.3:
        sim.step(sim.stable_dt())
        if formulation == "projection":
            assert sim.last["residual_after"] <= sim.params.tol
    comp = sim.compression()
    for measure, bound in sim.compression_bound().items():
        assert comp[measure] <= bound, (formulation, measure, comp[measure], bound)
    assert np.all(np.isfinite(sim.x[:nf]))
    assert sim.x[:nf, 0].min() > 0.0 and sim.x[:nf, 0].max() < 1.0 and sim.x[:nf, 1].min() > 0.0
    pool_top = 1.0 / 3.0
    assert sim.x[:nf, 1][drop].min() < pool_top + dx          # the drop reached the pool's surface
