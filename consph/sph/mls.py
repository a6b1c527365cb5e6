"""A kernel-weighted linear moving-least-squares fit of a particle field (Lancaster & Salkauskas 1981;
in SPH Dilts 1999, Eqs. 2-6; Colagrossi & Landrini 2003, Sec. 2.4, reinitialise the density with it).

At row a it minimises sum_b W_ab (f_b - c0 - c . (r_b - r_a))^2 over a and its listed neighbours b
that sample the field, and returns c0: linear fields are kept exactly (also where the support is
one-sided: walls, a free surface), particle-scale modes are removed (on an interior lattice it is the
Shepard average, gain 3e-4 on the checkerboard for the cubic spline at h = 1.3 dx).  A neighbourhood
too thin for a linear fit (moment pivot below 1e-8 of its scale) falls back to the Shepard average.

References
----------
- Lancaster, P. & Salkauskas, K. (1981), Math. Comput. 37, 141-158.
- Dilts, G.A. (1999), Int. J. Numer. Meth. Engng. 44, 1115-1155.
- Colagrossi, A. & Landrini, M. (2003), J. Comput. Phys. 191, 448-475.
"""
import numpy as np
from numba import njit

from consph.sph.kernels import kernel_id, w_q
from consph.sph.loops import PAIR_LOOP, over_rows
from consph.sph.neighbours import pair_delta


def mls_linear(n, kernel, h, dim, nl, field, sample, out):
    """out[a] (n,) = the linear-MLS value at rows a < n of ``field`` (N,) sampled where ``sample`` (N,) bool,
    over the lists ``nl`` (consph.sph.neighbours); every row a < n must sample itself or a neighbour."""
    x, im = nl.geometry()
    assert len(im) == dim
    field = np.ascontiguousarray(field, dtype=np.float64)
    sample = np.asarray(sample, dtype=np.bool_)
    ws = sample.astype(np.float64)                 # the sample as a weight 0 / 1 (times a finite W only)
    pf = np.where(sample, field, 0.0)              # the field where sampled, 0 elsewhere (no inf/nan enters a sum)
    over_rows(_mls_linear, 0, n, kernel.tag, h, nl.offsets, nl.indices, x, im, field, ws, pf, out)


@njit(**PAIR_LOOP)
def _mls_linear(lo, hi, tag, h, offsets, indices, x, images, p, ws, pf, out):
    """out[a] = c0 of the kernel-weighted linear fit of p over a's neighbours b with ws[b] = 1, rows lo .. hi-1.
    A gather (row a writes only out[a] and its own scratch): the same bits on any thread count.
    ``images`` a tuple (NeighbourList.geometry): the fit's size is a compile-time constant."""
    nb = len(images) + 1
    M = np.empty((nb, nb))
    rhs = np.empty(nb)
    for a in range(lo, hi):
        out[a] = _fit_row(a, tag, h, offsets, indices, x, images, p, ws, pf, M, rhs)


@njit(cache=True, inline="always")
def _fit_row(a, tag, h, offsets, indices, x, images, p, ws, pf, M, rhs):
    """c0 of row a's fit (M (nb, nb) and rhs (nb,): the row's scratch for the elimination).

    The moments M_rc = sum_b W phi_r phi_c (phi = (1, (r_b - r_a) / h)) and rhs_r = sum_b W phi_r p_b are
    summed in registers, each as (W phi_r) phi_c, both triangles (the two products round differently); the
    particle itself (phi = (1, 0)) first, then one straight loop over the neighbours, W = 0 beyond the support
    and where b does not sample (the weight ws[b], 0 or 1, times the
    finite shape)."""
    nd = len(images)
    nb = nd + 1
    kid = kernel_id(tag)
    inv_h = 1.0 / h
    xa0 = x[a, 0]
    xa1 = x[a, 1] if nd > 1 else 0.0
    xa2 = x[a, 2] if nd > 2 else 0.0
    W0 = w_q(kid, 0.0, nd) * ws[a]
    m00 = W0
    b0 = W0 * pf[a]
    m01 = m02 = m03 = 0.0
    m11 = m12 = m13 = m21 = m22 = m23 = m31 = m32 = m33 = 0.0
    b1 = b2 = b3 = 0.0
    for q in range(offsets[a], offsets[a + 1]):
        b = indices[q]
        r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, b, images)
        W = w_q(kid, np.sqrt(rsq) * inv_h, nd) * ws[b]          # 0 beyond the support and where b does not sample
        pb = pf[b]
        f1 = -r0 * inv_h                                        # (r_b - r_a) / h
        w1 = W * f1
        b0 += W * pb
        b1 += w1 * pb
        m00 += W
        m01 += w1
        m11 += w1 * f1
        if nd > 1:
            f2 = -r1 * inv_h
            w2 = W * f2
            b2 += w2 * pb
            m02 += w2
            m12 += w1 * f2
            m21 += w2 * f1
            m22 += w2 * f2
        if nd > 2:
            f3 = -r2 * inv_h
            w3 = W * f3
            b3 += w3 * pb
            m03 += w3
            m13 += w1 * f3
            m31 += w3 * f1
            m23 += w2 * f3
            m32 += w3 * f2
            m33 += w3 * f3
    if m00 == 0.0:
        return p[a]                         # no sample within the support: the row's own value
    shepard = b0 / m00
    # the moment matrix into the scratch (M_r0 = M_0r: W phi_r 1 = W 1 phi_r exactly)
    moments = ((m00, m01, m02, m03), (m01, m11, m12, m13), (m02, m21, m22, m23), (m03, m31, m32, m33))
    sums = (b0, b1, b2, b3)
    for r in range(nb):
        rhs[r] = sums[r]
        for c in range(nb):
            M[r, c] = moments[r][c]
    # Gaussian elimination with partial pivoting on the (dim+1) moment matrix
    scale = M[0, 0]
    for k in range(nb):
        piv = k
        for r in range(k + 1, nb):
            if abs(M[r, k]) > abs(M[piv, k]):
                piv = r
        if abs(M[piv, k]) <= 1e-8 * scale:
            return shepard
        if piv != k:
            for c in range(nb):
                M[k, c], M[piv, c] = M[piv, c], M[k, c]
            rhs[k], rhs[piv] = rhs[piv], rhs[k]
        for r in range(k + 1, nb):
            f = M[r, k] / M[k, k]
            for c in range(k, nb):
                M[r, c] -= f * M[k, c]
            rhs[r] -= f * rhs[k]
    for k in range(nb - 1, -1, -1):
        s = rhs[k]
        for c in range(k + 1, nb):
            s -= M[k, c] * rhs[c]
        rhs[k] = s / M[k, k]
    return rhs[0]
