"""Particle shifting: a small drift down the gradient of particle concentration.

Lind, Xu, Stansby & Rogers (2012), Incompressible smoothed particle hydrodynamics for
free-surface flows: a generalised diffusion-based algorithm for stability and
validations for impulsive flows and propagating waves, J. Comput. Phys. 231,
1499-1523 (Fick's-law shifting):

    delta r_a = -D grad C_a,   grad C_a = sum_b V_b grad_a W_ab,

with the diffusion coefficient (``scale``)

- ``"local"`` (Lind et al. 2012): D = A h |v_a| dt, A in [1, 6] (they use A = 2);
- ``"global"``: D = A h U dt with one speed U for all particles, here the scene's
  reference speed ``u_ref``: the scaling of Xu, Stansby & Laurence (2009), whose shift
  distance is C U_max dt, and of the delta+-SPH shifting of Sun et al. (2017), whose
  magnitude is set by the Mach number of the reference speed, not by the local speed.
  The local law vanishes at stagnation
  points, where a straining flow distorts the lattice most (Taylor-Green vortex:
  docs/decisions.md, 'Shifting: the global speed law and A = 6').

The fluid fields are carried along to first order, phi_a += delta r_a . grad phi_a
with grad phi_a = sum_b V_b (phi_b - phi_a) grad_a W_ab (Lind et al. 2012; Xu et al.
2009).  Only for scenes without a free surface (at a surface grad C points out of the
fluid and needs the treatment of Lind et al., Sec. 3, not implemented here).  Walls
count in C, so particles are pushed away from them as from crowded fluid.

References
----------
- Lind, S.J., Xu, R., Stansby, P.K. & Rogers, B.D. (2012), J. Comput. Phys. 231, 1499-1523.
- Xu, R., Stansby, P. & Laurence, D. (2009), Accuracy and stability in incompressible SPH
  (ISPH) based on the projection method and a new approach, J. Comput. Phys. 228, 6703-6725.
- Sun, P.N., Colagrossi, A., Marrone, S. & Zhang, A.M. (2017), The delta plus-SPH model,
  Comput. Methods Appl. Mech. Engrg. 315, 25-49.
"""
import numpy as np
from numba import njit, prange

from consph.sph.kernels import gradient_factor, norm
from consph.sph.neighbours import pair_vector

def shift(nf, space, nl, x, v, rho, m, A, dt, dr, dv, drho, u_global=-1.0):
    """Shift fluid rows in place; work arrays dr, dv (nf, dim) and drho (nf) get the increments.

    ``space``: kernel and domain (consph.sph.scene.Scene.pair_space); ``nl``: the neighbour lists
    (pair vectors are computed from ``x``, which the lists follow).  u_global < 0: D = A h |v_a| dt (local, Lind et al.
    2012); else D = A h u_global dt (global speed, m/s).  Three gather passes (displacement;
    increments of v and rho from the unshifted fields; update), so every thread reads only
    fields no other thread writes.
    """
    _shift(nf, space.kid, space.h, space.support, nl.offsets, nl.indices, x, v, rho, m, A, dt,
           dr, dv, drho, space.lo, space.length, space.periodic, u_global)


@njit(cache=True, parallel=True)
def _shift(nf, kid, h, support, offsets, indices, x, v, rho, m, A, dt, dr, dv, drho,
           lo, length, periodic, u_global):
    dim = x.shape[1]
    c = norm(kid, dim, h) / h
    rmax = support * h
    scratch = np.empty((nf, dim))                        # row a's pair vector r_ab (pair_vector: gather)
    for a in prange(nf):
        rab = scratch[a]
        speed = u_global
        if u_global < 0.0:
            s2 = 0.0
            for d in range(dim):
                s2 += v[a, d] * v[a, d]
            speed = np.sqrt(s2)
        D = A * h * speed * dt                           # Lind et al. 2012 (local) / Xu et al. 2009 (global)
        for d in range(dim):
            dr[a, d] = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            b = indices[q]
            F = gradient_factor(kid, c, h, rmax, pair_vector(x, a, b, length, periodic, rab), dim)
            if F == 0.0:
                continue
            F = F * m[b] / rho[b]
            for d in range(dim):
                dr[a, d] -= D * F * rab[d]               # delta r_a = -D grad C_a
    for a in prange(nf):
        rab = scratch[a]
        drho[a] = 0.0
        for d in range(dim):
            dv[a, d] = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            b = indices[q]
            if b >= nf:
                continue
            F = gradient_factor(kid, c, h, rmax, pair_vector(x, a, b, length, periodic, rab), dim)
            if F == 0.0:
                continue
            F = F * m[b] / rho[b]
            proj = 0.0
            for d in range(dim):
                proj += dr[a, d] * F * rab[d]            # delta r_a . V_b grad_a W_ab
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
