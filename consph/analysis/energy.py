"""The kinetic energy budget of a flow driven by moving walls: the walls' power and the viscous dissipation.

For the semi-discrete SPH system, dE_kin/dt = sum_a m_a v_a . f_a.  Split the viscous part of f (the
laminar and the artificial viscosity, fluid-fluid and fluid-wall pairs, the no-slip ghost velocities
of Adami, Hu & Adams 2012, Eqs. 22-23) by the velocity of the wall a pair reaches: a wall group k
moving at u_k exerts F_k = sum_a m_a f_a^(k) on the fluid and delivers the power P = sum_k u_k . F_k
(the wall's reaction times its velocity, Newton's third law pair by pair), and the viscous forces take
out D = P - sum_a m_a v_a . f_a^visc >= 0.  So dE_kin/dt = P - D + (the pressure's work, which is the
compression work in WCSPH and the constraint's in the constrained scheme) + (whatever the time
integration and particle shifting add): closing the budget measures those last terms.

Each part is the scheme's own RATES (consph.sph.rates.fluid_rates) on a filtered copy of the current
neighbour lists, so the pair terms are the ones the run integrates.
"""
import numpy as np

from consph.sph.boundaries import extrapolate_walls
from consph.sph.neighbours import NeighbourList
from consph.sph.rates import fluid_rates
from consph.sph.terms import viscous_only


def _restricted(nl, keep, nf):
    """The lists of ``nl`` restricted to the pairs whose column passes ``keep`` (a bool per column), each row
    still split at nf (the order within a row kept)."""
    offsets, indices = nl.offsets, nl.indices
    mask = keep[indices]
    rows = np.repeat(np.arange(offsets.size - 1), np.diff(offsets))
    counts = np.bincount(rows[mask], minlength=offsets.size - 1)
    below = np.bincount(rows[mask & (indices < nf)], minlength=offsets.size - 1)
    out = np.zeros_like(offsets)
    np.cumsum(counts, out=out[1:])
    return NeighbourList(out, np.ascontiguousarray(indices[mask]), nl.cutoff, nl.dim, out[:-1] + below)


def wall_power(sim):
    """(P, D) in W (per metre in 2D) at the current state of ``sim`` (a scheme with ``terms``): the power the
    moving walls deliver through the viscous terms, and the viscous dissipation (module docstring)."""
    nf, x, v, m = sim.nf, sim.x, sim.v, sim.m
    n = x.shape[0]
    if sim.terms.viscosity is None and sim.terms.morris is None and sim.terms.artvisc is None:
        return 0.0, 0.0
    terms = viscous_only(sim.terms, artificial=True)
    nl = sim.neighbour_lists()
    space = sim.scene.pair_space()
    rho, p = sim.rho.copy(), np.zeros(n)
    vg = np.zeros_like(v)
    if n > nf:
        extrapolate_walls(nf, space, nl, x, v, rho, p, None, None, vg, pressure=False)
    acc, drho = np.zeros((nf, x.shape[1])), np.zeros(nf)
    fluid_rates(nf, space, nl, x, v, vg, rho, p, m, terms, acc, drho)
    internal = float(np.sum(m[:nf] * np.einsum("ij,ij->i", v[:nf], acc)))
    power = 0.0
    moving = np.nonzero(np.any(v[nf:] != 0.0, axis=1))[0] + nf
    for u in np.unique(v[moving], axis=0) if moving.size else ():
        keep = np.zeros(n, bool)
        keep[moving[np.all(v[moving] == u, axis=1)]] = True
        fluid_rates(nf, space, _restricted(nl, keep, nf), x, v, vg, rho, p, m, terms, acc, drho)
        power += float(u @ np.sum(m[:nf, None] * acc, axis=0))
    return power, power - internal
