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
from numba import njit, prange

from consph.sph.kernels import w_q
from consph.sph.neighbours import pair_vector


def mls_linear(n, kernel, h, dim, nl, field, sample, out):
    """out[a] (n,) = the linear-MLS value at rows a < n of ``field`` (N,) sampled where ``sample`` (N,) bool,
    over the lists ``nl`` (consph.sph.neighbours); every row a < n must sample itself or a neighbour."""
    _mls_linear(n, kernel.kid, h, kernel.support, dim, nl.offsets, nl.indices, *nl.geometry(), field, sample, out)


@njit(cache=True, parallel=True)
def _mls_linear(nf, kid, h, support, dim, offsets, indices, x, length, periodic, p, sample, out):
    """out[a] = c0 of the kernel-weighted linear fit of p over a's neighbours b with sample[b], (nf,).
    A parallel gather (row a writes only out[a] and its own scratch): the same bits on any thread count."""
    nb = dim + 1
    Ms = np.empty((nf, nb, nb))
    rhss = np.empty((nf, nb))
    phis = np.empty((nf, nb))
    rab = np.empty((nf, dim))
    for a in prange(nf):
        out[a] = _fit_row(a, kid, h, support, dim, offsets, indices, x, length, periodic, p, sample,
                          Ms[a], rhss[a], phis[a], rab[a])


@njit(cache=True)
def _fit_row(a, kid, h, support, dim, offsets, indices, x, length, periodic, p, sample, M, rhs, phi, rab):
    """c0 of row a's fit (the moment matrix M, rhs, phi and rab: the row's scratch)."""
    nb = dim + 1
    rmax = support * h
    for r in range(nb):
        rhs[r] = 0.0
        for c in range(nb):
            M[r, c] = 0.0
    sw = 0.0
    sp = 0.0
    for q in range(offsets[a], offsets[a + 1] + 1):
        if q == offsets[a + 1]:             # the particle itself
            b = np.int64(a)                 # (a prange index is unsigned: unify as int64)
            wr = 0.0
        else:
            b = np.int64(indices[q])
            wr = pair_vector(x, a, b, length, periodic, rab)
        if not sample[b] or wr >= rmax:
            continue
        W = w_q(kid, wr / h, dim)
        phi[0] = 1.0
        for d in range(dim):
            phi[d + 1] = 0.0 if b == a else -rab[d] / h     # (r_b - r_a) / h
        for r in range(nb):
            rhs[r] += W * phi[r] * p[b]
            for c in range(nb):
                M[r, c] += W * phi[r] * phi[c]
        sw += W
        sp += W * p[b]
    if sw == 0.0:
        return p[a]                         # no sample within the support: the row's own value
    shepard = sp / sw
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
