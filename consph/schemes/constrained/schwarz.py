"""Overlapping block-Jacobi (additive Schwarz) preconditioning of the equality solves.

Why: on disordered particles the operator A = (dt^2/2) J M^-1 J^T + eps I of
:mod:`consph.schemes.constrained.operator` has a band of small eigenvalues that are not smooth
(near-null vectors of J^T: multiplier patterns that exert almost no force, the checkerboard of
a lattice spread out by disorder): they slow Jacobi-PCG down, a coarse space does not
represent them, and local exact solves do (docs/decisions.md, 'Preconditioners: Schwarz,
Jacobi, AMG'); the choice by name: :mod:`consph.schemes.constrained.preconditioners`.

The preconditioner.  The constraint rows are binned on ``ngrids`` cell grids of
``block`` particle spacings, the second shifted by half a block along every axis
(2 grids of 6 spacings, :class:`consph.schemes.constrained.preconditioners.SchwarzPrecond`; docs/decisions.md, 'Schwarz block size and grids').  On
every block B of every grid the dense principal submatrix A_BB is assembled from the
pair gradients (A_jk = coef sum_i (1/m_i) grad_i sigma_j . grad_i sigma_k + eps delta_jk,
accumulated particle by particle, so each i costs (rows of B it touches)^2) and
Cholesky-factorised in double precision; M^-1 r = sum over grids and blocks of
R_B^T A_BB^-1 R_B r, symmetric positive definite (additive Schwarz with overlap; Smith,
Bjorstad & Gropp 1996, Sec. 1.3).  Jacobi is the special case of one grid of one-row
blocks.  The factors are stored packed (lower triangles) in single precision: a
preconditioner needs no more, and an application, memory-bound out of cache, streams less
(docs/decisions.md, 'Single-precision factors').

Every block is built and applied by one thread from its own rows (blocks of one grid are
disjoint), in a fixed order, so the result is bit-identical for any number of threads.

References
----------
- Smith, B.F., Bjorstad, P.E. & Gropp, W.D. (1996), Domain Decomposition: Parallel
  Multilevel Methods for Elliptic Partial Differential Equations, Cambridge University Press.
- Saad, Y. (2003), Iterative Methods for Sparse Linear Systems, 2nd ed., SIAM, Sec. 14.3
  (additive Schwarz as a preconditioner for CG).
"""
import numpy as np
from numba import get_num_threads, get_thread_id, njit, prange



def blocks(x, dx, box, block, ngrids):
    """Bin the rows at positions ``x`` (n, dim) into cell blocks on ``ngrids`` shifted grids.

    Returns (grid_ptr (ngrids+1,), bptr (nblocks+1,), brows (ngrids * n,)): the blocks of
    grid g are grid_ptr[g] .. grid_ptr[g+1]-1, the rows of block b are brows[bptr[b]:bptr[b+1]].
    Periodic axes wrap (a whole number of blocks per period).
    """
    n, dim = x.shape
    size = block * dx
    grid_ptr, bptr, brows = [0], [np.zeros(1, np.int64)], []
    nb_total = 0
    for g in range(ngrids):
        shift = 0.5 * g * size
        cell = np.zeros(n, np.int64)
        for a in range(dim):
            L = float(box.length[a])
            if box.periodic[a]:
                nb = max(1, int(L // size))
                c = np.floor(np.mod(x[:, a] - box.lo[a] + shift, L) / (L / nb)).astype(np.int64) % nb
            else:
                lo = float(x[:, a].min()) - shift
                c = np.floor((x[:, a] - lo) / size).astype(np.int64)
                nb = int(c.max()) + 1
            cell = cell * nb + c
        order = np.argsort(cell, kind="stable")
        keys, counts = np.unique(cell[order], return_counts=True)
        brows.append(order.astype(np.int64))
        bptr.append(bptr[-1][-1] + np.cumsum(counts))
        nb_total += keys.size
        grid_ptr.append(nb_total)
    return np.array(grid_ptr, np.int64), np.concatenate(bptr), np.concatenate(brows)


@njit(cache=True, parallel=True)
def _factor(bptr, brows, fptr, gptr, gidx, gvec, m, coef, eps, nmove, nth, nmax, fval):
    """Cholesky factors L of A_BB for every block b, the lower triangle packed by rows (entry (a, c),
    c <= a, at fval[fptr[b] + a (a + 1) / 2 + c]), in single precision; assembled and factorised in
    double.  ``nth``: the number of threads (one scratch each), ``nmax``: the largest block."""
    dim = gvec.shape[1]
    head = np.full((nth, nmove), -1, np.int64)
    work = np.empty((nth, nmax, nmax))
    nblocks = bptr.size - 1
    for b in prange(nblocks):
        tid = get_thread_id()
        hd = head[tid]
        r0, n = bptr[b], bptr[b + 1] - bptr[b]
        ne = 0
        for a in range(n):
            j = brows[r0 + a]
            ne += gptr[j + 1] - gptr[j] + 1
        e_loc = np.empty(ne, np.int64)       # local row of each entry grad_i sigma_j
        e_vec = np.empty((ne, dim))
        e_next = np.empty(ne, np.int64)
        touched = np.empty(ne, np.int64)
        nt = 0
        e = 0
        for a in range(n):
            j = brows[r0 + a]
            for q in range(gptr[j], gptr[j + 1] + 1):
                if q < gptr[j + 1]:
                    i = gidx[q]                  # grad_i sigma_j = -m_i G_ji (i != j)
                    if i >= nmove:
                        continue
                    for d in range(dim):
                        e_vec[e, d] = -m[i] * gvec[q, d]
                else:
                    i = j                        # grad_j sigma_j = sum_k m_k G_jk
                    if i >= nmove:
                        continue
                    for d in range(dim):
                        s = 0.0
                        for qq in range(gptr[j], gptr[j + 1]):
                            s += m[gidx[qq]] * gvec[qq, d]
                        e_vec[e, d] = s
                e_loc[e] = a
                if hd[i] < 0:
                    touched[nt] = i
                    nt += 1
                e_next[e] = hd[i]
                hd[i] = e
                e += 1
        A = work[tid]
        for a in range(n):
            for c in range(a + 1):
                A[a, c] = 0.0
        for t in range(nt):
            i = touched[t]
            w = coef / m[i]
            e1 = hd[i]
            while e1 >= 0:                       # the lower triangle: each pair of entries once
                a1 = e_loc[e1]
                e2 = e1
                while e2 >= 0:
                    s = 0.0
                    for d in range(dim):
                        s += e_vec[e1, d] * e_vec[e2, d]
                    a2 = e_loc[e2]
                    if a1 >= a2:
                        A[a1, a2] += w * s
                    else:
                        A[a2, a1] += w * s
                    e2 = e_next[e2]
                e1 = e_next[e1]
            hd[i] = -1
        for a in range(n):
            A[a, a] += eps
        # Cholesky A = L L^T in place (lower triangle)
        for c in range(n):
            s = A[c, c]
            for k in range(c):
                s -= A[c, k] * A[c, k]
            if s <= 0.0:                         # a numerically singular block: keep its diagonal
                s = max(A[c, c], 1e-300)
            A[c, c] = np.sqrt(s)
            for r in range(c + 1, n):
                s = A[r, c]
                for k in range(c):
                    s -= A[r, k] * A[c, k]
                A[r, c] = s / A[c, c]
        f0 = fptr[b]
        for a in range(n):
            for c in range(a + 1):
                fval[f0 + a * (a + 1) // 2 + c] = A[a, c]


@njit(cache=True, parallel=True)
def _apply(grid_ptr, bptr, brows, fptr, fval, w, r, z):
    """z = sum over grids and blocks of R_B^T (L L^T)^-1 R_B r; ``w`` is scratch (brows.size,):
    each block's rows are gathered into its contiguous slice w[bptr[b]:bptr[b+1]] and solved there."""
    nb = bptr.size - 1
    for b in prange(nb):
        r0, n = bptr[b], bptr[b + 1] - bptr[b]
        f0 = fptr[b]
        y = w[r0:r0 + n]
        for a in range(n):                       # L y = r_B (row a of L is contiguous)
            ra = f0 + a * (a + 1) // 2
            s = r[brows[r0 + a]]
            for k in range(a):
                s -= fval[ra + k] * y[k]
            y[a] = s / fval[ra + a]
        for a in range(n - 1, -1, -1):           # L^T u = y, by rows of L: u_a, then remove it from y_k, k < a
            ra = f0 + a * (a + 1) // 2
            y[a] /= fval[ra + a]
            ya = y[a]
            for k in range(a):
                y[k] -= fval[ra + k] * ya
    for j in range(z.size):
        z[j] = 0.0
    for g in range(grid_ptr.size - 1):           # grid by grid: the blocks of one grid are disjoint
        for b in prange(grid_ptr[g], grid_ptr[g + 1]):
            for q in range(bptr[b], bptr[b + 1]):
                z[brows[q]] += w[q]


class Schwarz:
    """The preconditioner of an operator (consph.schemes.constrained.operator.Operator) at row positions ``x``."""

    def __init__(self, op, x, dx, box, block, ngrids):
        self.grid_ptr, self.bptr, self.brows = blocks(x[:op.n_rows], dx, box, block, ngrids)
        sizes = np.diff(self.bptr)
        self.fptr = np.zeros(sizes.size + 1, np.int64)
        np.cumsum(sizes * (sizes + 1) // 2, out=self.fptr[1:])
        self.fval = np.empty(int(self.fptr[-1]), np.float32)
        _factor(self.bptr, self.brows, self.fptr, op.gptr, op.gidx, op.gvec, op.m, op.coef, op.eps, op.n_moving,
                get_num_threads(), int(sizes.max()), self.fval)
        self._w = np.empty(self.brows.size)     # scratch of the application

    def args(self):
        return self.grid_ptr, self.bptr, self.brows, self.fptr, self.fval, self._w

    def apply(self, r):
        z = np.empty_like(r)
        _apply(*self.args(), np.asarray(r, np.float64), z)
        return z

