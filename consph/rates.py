"""RATES: the one loop that lifts the pair terms of :mod:`consph.pairs` into sums.

For every fluid particle a (in parallel, each thread writing only its own rows)
the loop visits the CSR neighbours b of a and accumulates dv_a/dt and drho_a/dt
(the seed's RATES subroutine).  Every optional term arrives as an array of its
parameters or ``None``: numba compiles one specialisation per combination and
prunes the terms a scene did not declare, so no flag is tested inside the loop.

Particles are ordered fluid first: rows 0 .. nf-1 are fluid, the rest walls.  For
a wall neighbour b the viscous term uses the no-slip ghost velocity ``vg[b]``
(Adami, Hu & Adams 2012, Eq. 23), all other terms the prescribed wall velocity.
"""
import numpy as np
from numba import njit, prange

from .kernels import dw_q, norm
from .neighbours import pair_vector
from .pairs import (artificial_viscosity, constraint_force, continuity, density_diffusion,
                    laminar_viscosity, morris_viscosity, pressure_gradient)


@njit(cache=True, parallel=True)
def fluid_rates(nf, kid, h, support, offsets, indices, x, length, periodic, v, vg, rho, p, m,
                pressure, viscosity, morris, artvisc, body, diffusion, constraint, acc, drho):
    """dv/dt and drho/dt of the fluid particles.

    Parameters
    ----------
    nf : int                      number of fluid particles (rows 0 .. nf-1)
    kid, h, support               kernel id, smoothing length (m), support / h
    offsets, indices              CSR neighbour lists (see consph.neighbours)
    x, length, periodic           positions (N, dim) and the box: pair vectors r_ab are
                                  computed here (consph.neighbours.pair_vector)
    v, vg : (N, dim)              velocities; wall ghost velocities in rows >= nf
    rho, p, m : (N,)              density (kg/m^3), pressure (Pa), mass (kg)
    pressure : (1,) or None       Tait pressure gradient on
    viscosity : (1,) or None      (mu,) Monaghan-Cleary viscosity, dynamic mu (Pa s)
    morris : (1,) or None         (mu,) Morris et al. (1997) viscosity
    artvisc : (2,) or None        (alpha, c) Monaghan artificial viscosity
    body : (dim,) or None         uniform body acceleration (m/s^2)
    diffusion : (2,) or None      (delta, c0) delta-SPH density diffusion
    constraint : (N + 1,) or None (lam_0 .. lam_{N-1}, rho0) constraint force
    acc : (nf, dim), drho : (nf,) outputs (m/s^2, kg/m^3/s)
    """
    dim = v.shape[1]
    c = norm(kid, dim, h) / h
    rmax = support * h
    scratch = np.empty((nf, dim))                  # row a's pair vector (gather: no sharing)
    for a in prange(nf):
        rab = scratch[a]
        for d in range(dim):
            acc[a, d] = 0.0 if body is None else body[d]
        drho_a = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            b = indices[q]
            r = pair_vector(x, a, b, length, periodic, rab)
            if r >= rmax or r == 0.0:
                continue
            F = c * dw_q(kid, r / h, dim) / r          # grad_a W_ab = F r_ab
            vdotr = 0.0
            for d in range(dim):
                vdotr += (v[a, d] - v[b, d]) * rab[d]
            s = 0.0
            if pressure is not None:
                s += pressure_gradient(m[b], p[a], rho[a], p[b], rho[b])
            if constraint is not None:
                s += constraint_force(m[a], m[b], constraint[a], constraint[b], constraint[-1])
            if viscosity is not None:
                vgdotr = vdotr
                if b >= nf:
                    vgdotr = 0.0
                    for d in range(dim):
                        vgdotr += (v[a, d] - vg[b, d]) * rab[d]
                s += laminar_viscosity(m[b], rho[a], rho[b], viscosity[0], vgdotr, r * r, h, dim)
            if morris is not None:
                sm = morris_viscosity(m[b], rho[a], rho[b], morris[0], F, r * r, h)
                for d in range(dim):
                    acc[a, d] += sm * (v[a, d] - (vg[b, d] if b >= nf else v[b, d]))
            if artvisc is not None:
                s += artificial_viscosity(m[b], rho[a], rho[b], vdotr, r * r, h, artvisc[0], artvisc[1])
            s *= F
            for d in range(dim):
                acc[a, d] += s * rab[d]
            drho_a += continuity(m[b], rho[a], rho[b], vdotr, F)
            if diffusion is not None and b < nf:
                drho_a += density_diffusion(m[b], rho[a], rho[b], r * r, F, h, diffusion[0], diffusion[1])
        drho[a] = drho_a



def declared_terms(scene, rho0):
    """Parameter arrays of a scene's viscosity and body force: (monaghan, morris, body).

    Each is an array or None (None: not declared, pruned from RATES); mu = rho0 nu.
    """
    from .scene import Viscosity
    visc = scene.term(Viscosity)
    nu = visc.nu if visc else 0.0
    mu = np.array([rho0 * nu]) if nu > 0 else None
    return (mu if visc and visc.form == "monaghan" else None, mu if visc and visc.form == "morris" else None,
            scene.body_acceleration())


def viscous_eigenvalue(sim, iters=60):
    """Largest |eigenvalue| (1/s) of the linear map v -> viscous dv/dt at frozen positions.

    ``sim`` is an integrator (its scene, x, rho, m, neighbour lists and ``_visc``,
    ``_morris``); walls are held at rest, with their no-slip ghost velocities.
    Power iteration from a fixed pseudo-random start (deterministic).  0 without viscosity.
    """
    if sim._visc is None and sim._morris is None:
        return 0.0
    from .boundaries import extrapolate_walls
    s, nl, nf = sim.scene, sim.neighbours.nl, sim.nf
    k, b, dim = s.kernel, s.box, s.dim
    rng = np.random.default_rng(12345)
    n = sim.m.size
    u = np.zeros((n, dim))
    u[:nf] = rng.standard_normal((nf, dim))
    acc, drho, vg = np.zeros((nf, dim)), np.zeros(nf), np.zeros((n, dim))
    p, rho = np.zeros(n), sim.rho.copy()
    lam = 0.0
    for _ in range(iters):
        u[:nf] /= np.linalg.norm(u[:nf])
        if n > nf:
            extrapolate_walls(nf, k.kid, s.h, k.support, nl.offsets, nl.indices, sim.x, b.length, b.periodic,
                              u, rho, p, None, None, vg)
        fluid_rates(nf, k.kid, s.h, k.support, nl.offsets, nl.indices, sim.x, b.length, b.periodic, u, vg, rho, p,
                    sim.m, None, sim._visc, sim._morris, None, None, None, None, acc, drho)
        lam = float(np.linalg.norm(acc))
        u[:nf] = acc
    return lam
