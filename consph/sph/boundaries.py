"""Solid walls of fixed or moving particles (Adami, Hu & Adams 2012).

Wall particles fill the kernel support behind a wall.  Before every RATES their
pressure is extrapolated from the fluid, with the hydrostatic correction of the
body acceleration, and their density follows from the EOS; their no-slip ghost
velocity mirrors the smoothed fluid velocity about the prescribed wall velocity.

References
----------
- Adami, S., Hu, X.Y. & Adams, N.A. (2012), A generalized wall boundary condition
  for smoothed particle hydrodynamics, J. Comput. Phys. 231, 7057-7075.
"""
import numpy as np
from numba import njit

from consph.sph.eos import tait_density
from consph.sph.kernels import kernel_id, norm, w_q
from consph.sph.loops import PAIR_LOOP, over_rows
from consph.sph.neighbours import pair_delta


def extrapolate_walls(nf, space, nl, x, v, rho, p, body, eos, vg, pressure=True, wall_acc=None):
    """Wall rows nf .. N-1: ghost velocity ``vg`` and, if ``eos`` is given, p and rho.

    Parameters
    ----------
    space : PairSpace       kernel and domain (consph.sph.scene.Scene.pair_space)
    nl : NeighbourList      lists split at nf (consph.sph.neighbours, ``split_at``): a wall row's fluid columns
    x, v, vg : (N, dim)     positions (m), velocities and ghost velocities (m/s)
    rho, p : (N,)           density (kg/m^3) and pressure (Pa)
    body : (dim,) or None   body acceleration g (m/s^2); walls are not accelerated
    eos : (4,) or None      (rho0, c0, gamma, p_background) of the Tait EOS for the wall density (Eq. 28); None
                            leaves rho alone
    pressure : bool         extrapolate the wall pressure p (Eq. 27); False leaves p alone
    wall_acc : (N, dim) or None  the walls' accelerations a_w (m/s^2; bodies with a prescribed motion,
                            consph.sph.motion): Eq. 27 takes g - a_w; None: walls at rest or uniform motion

    One compiled specialisation per kernel and box serves every call (a pair loop costs seconds to
    compile): an absent body force or EOS reaches the loop as a placeholder array and a flag.
    """
    dim = x.shape[1]
    over_rows(_extrapolate, nf, x.shape[0], nf, space.tag, space.h, nl.offsets, nl.split, nl.indices, x,
              space.images, v, rho, p, np.zeros(dim) if body is None else body, _NO_EOS if eos is None else eos, vg,
              pressure, eos is not None, _NO_ACC if wall_acc is None else wall_acc, wall_acc is not None)


def wall_pressure(nf, space, nl, x, v, rho, p, body, wall_acc=None):
    """Wall rows nf .. N-1 of ``p`` (Pa) from the fluid (Adami et al. 2012, Eq. 27, with the body force and
    the walls' accelerations), nothing else changed (the constrained scheme's pressure of walls without
    multipliers)."""
    extrapolate_walls(nf, space, nl, x, v, rho, p, body, None, np.empty_like(v), pressure=True, wall_acc=wall_acc)


_NO_EOS = np.array([1.0, 1.0, 1.0, 0.0])     # the placeholder of an absent EOS (the flag ``density`` is then False)
_NO_ACC = np.zeros((1, 3))                   # the placeholder of absent wall accelerations (flag ``accel`` False)


@njit(**PAIR_LOOP)
def _extrapolate(lo, hi, nf, tag, h, offsets, split, indices, x, images, v, rho, p, body, eos, vg, pressure,
                 density, wall_acc, accel):
    """Wall rows lo .. hi-1 (>= nf): each wall row w sums its fluid columns (offsets[w] .. split[w]) in one
    straight loop: Shepard sums of W, v W and (p_f + rho_f (g - a_w) . r_wf) W."""
    n = v.shape[0]
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h)
    inv_h = 1.0 / h
    for w in range(lo, hi):
        xw0, xw1, xw2 = x[w, 0], x[w, 1] if dim > 1 else 0.0, x[w, 2] if dim > 2 else 0.0
        # (g - a_w), constant over the row
        g0 = body[0] - (wall_acc[w, 0] if accel else 0.0)
        g1 = (body[1] - (wall_acc[w, 1] if accel else 0.0)) if dim > 1 else 0.0
        g2 = (body[2] - (wall_acc[w, 2] if accel else 0.0)) if dim > 2 else 0.0
        sw = sp = 0.0
        u0 = u1 = u2 = 0.0
        for q in range(offsets[w], split[w]):
            b = indices[q]
            r0, r1, r2, rsq = pair_delta(xw0, xw1, xw2, x, b, images)      # r_wf = r_w - r_f
            W = c * w_q(kid, np.sqrt(rsq) * inv_h, dim)                       # 0 beyond the support
            sw += W
            sp += (p[b] + rho[b] * (g0 * r0 + g1 * r1 + g2 * r2)) * W        # Adami et al. 2012, Eq. 27
            u0 += v[b, 0] * W
            if dim > 1:
                u1 += v[b, 1] * W
            if dim > 2:
                u2 += v[b, 2] * W
        if sw > 0.0:
            isw = 1.0 / sw
            vg[w, 0] = 2.0 * v[w, 0] - u0 * isw                              # Adami et al. 2012, Eqs. 22-23
            if dim > 1:
                vg[w, 1] = 2.0 * v[w, 1] - u1 * isw
            if dim > 2:
                vg[w, 2] = 2.0 * v[w, 2] - u2 * isw
            if pressure:
                p[w] = sp * isw
        else:
            for d in range(dim):
                vg[w, d] = v[w, d]
            if pressure:
                p[w] = eos[3]                              # no fluid in reach: the background pressure
        if density:
            rho[w] = tait_density(p[w], eos[0], eos[1], eos[2], eos[3])  # Adami et al. 2012, Eq. 28
