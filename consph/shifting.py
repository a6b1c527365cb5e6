"""Particle shifting: a small drift down the gradient of particle concentration.

Lind, Xu, Stansby & Rogers (2012), Incompressible smoothed particle hydrodynamics for
free-surface flows: a generalised diffusion-based algorithm for stability and
validations for impulsive flows and propagating waves, J. Comput. Phys. 231,
1499-1523 (Fick's-law shifting):

    delta r_a = -D grad C_a,   grad C_a = sum_b V_b grad_a W_ab,   D = A h |v_a| dt,

with A = 2 (their recommended range is 1-6); the fluid fields are carried along to
first order, phi_a += delta r_a . grad phi_a with grad phi_a = sum_b V_b (phi_b - phi_a)
grad_a W_ab.  Only for scenes without a free surface (at a surface grad C points out
of the fluid and needs the treatment of Lind et al., Sec. 3, not implemented here).
Walls count in C, so particles are pushed away from them as from crowded fluid.
"""
import numpy as np
from numba import njit, prange

from .kernels import dw_q, norm


@njit(cache=True, parallel=True)
def shift(nf, kid, h, support, offsets, indices, rij, dist, x, v, rho, m, A, dt, dr, dv, drho,
          lo, length, periodic):
    """Shift fluid rows in place; work arrays dr, dv (nf, dim) and drho (nf) get the increments.

    Three gather passes (displacement; increments of v and rho from the unshifted fields;
    update), so every thread reads only fields no other thread writes.
    """
    dim = x.shape[1]
    c = norm(kid, dim, h) / h
    rmax = support * h
    for a in prange(nf):
        speed = 0.0
        for d in range(dim):
            speed += v[a, d] * v[a, d]
        D = A * h * np.sqrt(speed) * dt
        for d in range(dim):
            dr[a, d] = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            r = dist[q]
            if r >= rmax or r == 0.0:
                continue
            b = indices[q]
            F = c * dw_q(kid, r / h, dim) / r * m[b] / rho[b]
            for d in range(dim):
                dr[a, d] -= D * F * rij[q, d]            # delta r_a = -D grad C_a
    for a in prange(nf):
        drho[a] = 0.0
        for d in range(dim):
            dv[a, d] = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            r = dist[q]
            b = indices[q]
            if r >= rmax or r == 0.0 or b >= nf:
                continue
            F = c * dw_q(kid, r / h, dim) / r * m[b] / rho[b]
            proj = 0.0
            for d in range(dim):
                proj += dr[a, d] * F * rij[q, d]         # delta r_a . V_b grad_a W_ab
            drho[a] += (rho[b] - rho[a]) * proj
            for d in range(dim):
                dv[a, d] += (v[b, d] - v[a, d]) * proj
    for a in prange(nf):
        rho[a] += drho[a]
        for d in range(dim):
            v[a, d] += dv[a, d]
            x[a, d] += dr[a, d]
            if periodic[d]:
                x[a, d] = lo[d] + (x[a, d] - lo[d]) % length[d]
