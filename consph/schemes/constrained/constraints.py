"""Density constraints of incompressible SPH, their Jacobian and matrix-free products.

One constraint per FLUID particle j (Ellero, Serrano & Espanol 2007, Eq. 20)::

    sigma_j(r) = rho_j(r) / rho0 - 1,     rho_j = sum_k m_k W(|r_j - r_k|, h)

with the self term m_j W(0) included.  Wall particles count in the sum but do not
move and carry no constraint, so J has n_fluid rows and n_fluid * dim columns
(column i * dim + d is coordinate d of fluid particle i).  Its entries are

    grad_i sigma_j = (m_i / rho0) grad_i W_ij                 (i != j)
    grad_j sigma_j = (1 / rho0) sum_k m_k grad_j W_jk          (k over all neighbours)

with grad_i W_ij = F_ij r_ij, F_ij = (dW/dr) / r_ij, r_ij = r_i - r_j.

Choice of rho0: the constraint's rest density is the *summation* density of an
interior particle of the initial lattice whose support is full (:func:`reference_density`), not the
nominal rho0 of the scene: a lattice with spacing dx sums to a slightly different
value, and a mismatch would push every particle at step 1.  For scenes without
walls and with every axis periodic, every particle is interior and the mean
initial summation density of the fluid is used.

The constraint force on fluid particle a is -(1/m_a) (J^T lam)_a, whose pair form
-(lam_a m_b / m_a + lam_b) / rho0 grad_a W_ab is :func:`consph.sph.pairs.constraint_force`.

The solvers' products do not call :func:`jt_lam` and :func:`j_u` (which evaluate the
kernel derivative in every product): :func:`pair_gradients` stores G_jk = grad_j W_jk / rho0
for the pairs within the support once per operator, and :func:`minv_jt_pairs`,
:func:`j_pairs` and the operator's diagonal multiply and add only (the dam break's solve
2.2 times faster: docs/decisions.md, 'Pair gradients').

All loops gather (each thread writes only its own rows), so 1 and 2 threads give
identical bits.

References
----------
- Ellero, M., Serrano, M. & Espanol, P. (2007), Incompressible smoothed particle
  hydrodynamics, J. Comput. Phys. 226, 1731-1752.
- Bodin, K., Lacoursiere, C. & Servin, M. (2012), Constraint fluids, IEEE Trans.
  Vis. Comput. Graph. 18(3), 516-526.
"""
import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from consph.sph.kernels import gradient_factor, norm, w_q
from consph.sph.neighbours import pair_components, pair_vector


@njit(cache=True, parallel=True)
def _density(nf, kid, h, support, dim, offsets, indices, x, length, periodic, m, out, counts, held):
    c = norm(kid, dim, h)
    w0 = w_q(kid, 0.0, dim)
    rmax = support * h
    nd = len(length)
    count = counts.size > 0
    for j in prange(nf):
        xa0 = x[j, 0]
        xa1 = x[j, 1] if nd > 1 else 0.0
        xa2 = x[j, 2] if nd > 2 else 0.0
        s = m[j] * w0
        cnt = 0
        wall_row = j >= held                       # counts no columns k >= held (pair_gradients' rule)
        for q in range(offsets[j], offsets[j + 1]):
            k = indices[q]
            r = np.sqrt(pair_components(xa0, xa1, xa2, x, k, length, periodic)[3])
            if r < rmax:
                s += m[k] * w_q(kid, r / h, dim)
                cnt += r > 0.0 and not (wall_row and k >= held)
        out[j] = c * s
        if count:
            counts[j] = cnt


def density(nf, kernel, h, nl, m, dim, out=None, counts=None, held=None):
    """Summation density (kg/m^3) of the fluid rows, (nf,), self term included; with ``counts`` (nf,) int64
    also each row's number of pairs with 0 < r < support (what :func:`pair_gradients` stores for the same
    positions and the same ``held``: given to it, it skips its counting pass)."""
    out = np.empty(nf) if out is None else out
    _density(nf, kernel.kid, h, kernel.support, dim, nl.offsets, nl.indices, *nl.geometry(), m, out,
             _NO_COUNTS if counts is None else counts, _ALL if held is None else int(held))
    return out


_NO_COUNTS = np.empty(0, dtype=np.int64)
_ALL = 2 ** 62          # ``held`` of none: every pair kept


def reference_density(scene, nl, m, full_rel=1e-3):
    """The constraint's rest density (kg/m^3): see the module docstring.

    Fully periodic scenes without walls: the mean initial summation density of the
    fluid.  Otherwise the summation density of the fluid particle that lies farthest from
    the fluid's bounding-box boundary (of several, the lexicographically smallest position:
    the same particle in any row order), if its kernel support is full: its kernel sum
    sum_j (m_j / rho0) W_ij (rho0 the scene's) within ``full_rel`` of the lattice's,
    :meth:`consph.sph.kernels.Kernel.lattice_sum`.  Else (that particle sits beside the gap
    between two bodies of water, or on a perturbed lattice) the lattice's own summation
    density rho0 x lattice_sum, the density of a full support at the scene's dx and h.
    """
    nf = scene.particles.n_fluid
    rho = density(nf, scene.kernel, scene.h, nl, m, scene.dim)
    if bool(np.all(scene.box.periodic)) and scene.particles.n == nf:
        return float(np.mean(rho))
    x = scene.wrapped(scene.particles.x)[:nf]
    depth = np.full(nf, np.inf)
    for a in range(scene.dim):
        if scene.box.periodic[a]:
            continue
        depth = np.minimum(depth, np.minimum(x[:, a] - x[:, a].min(), x[:, a].max() - x[:, a]))
    if not np.all(np.isfinite(depth)):
        return float(np.mean(rho))
    best = np.nonzero(depth == depth.max())[0]
    # ties: the lexicographically smallest position (the first in lattice order), whatever the row order
    rho_best = float(rho[best[np.lexsort(x[best].T[::-1])[0]]])
    full = scene.rho0 * scene.kernel.lattice_sum(scene.dx, scene.h, scene.dim)
    return rho_best if abs(rho_best - full) <= full_rel * full else full


@njit(cache=True, parallel=True)
def _self_grad(nf, kid, h, support, dim, offsets, indices, x, length, periodic, m, rho0, g):
    """g[j] = grad_j sigma_j = (1/rho0) sum_k m_k F_jk r_jk, (nf, dim)."""
    c = norm(kid, dim, h) / h
    rmax = support * h
    scratch = np.empty((nf, dim))
    for j in prange(nf):
        rq = scratch[j]
        for d in range(dim):
            g[j, d] = 0.0
        for q in range(offsets[j], offsets[j + 1]):
            F = gradient_factor(kid, c, h, rmax, pair_vector(x, j, indices[q], length, periodic, rq), dim)
            if F == 0.0:
                continue
            s = m[indices[q]] * F / rho0
            for d in range(dim):
                g[j, d] += s * rq[d]


@njit(cache=True, parallel=True)
def _jac_count(nc, nf, h, support, offsets, indices, x, length, periodic, dim, counts):
    rmax = support * h
    scratch = np.empty((nc, dim))
    for j in prange(nc):
        cnt = 1 if j < nf else 0
        for q in range(offsets[j], offsets[j + 1]):
            if indices[q] < nf:
                r = pair_vector(x, j, indices[q], length, periodic, scratch[j])
                if r < rmax and r > 0.0:
                    cnt += 1
        counts[j] = cnt * dim


@njit(cache=True, parallel=True)
def _jac_fill(nc, nf, kid, h, support, dim, offsets, indices, x, length, periodic, m, rho0, g, jptr, jcol, jval):
    """Row j of J: grad_j sigma_j (moving j, from ``g``) then grad_i sigma_j = -(m_i/rho0) F_ji r_ji per fluid i."""
    c = norm(kid, dim, h) / h
    rmax = support * h
    scratch = np.empty((nc, dim))
    for j in prange(nc):
        rq = scratch[j]
        p = jptr[j]
        if j < nf:
            for d in range(dim):
                jcol[p] = j * dim + d
                jval[p] = g[j, d]
                p += 1
        for q in range(offsets[j], offsets[j + 1]):
            i = indices[q]
            if i >= nf:
                continue
            r = pair_vector(x, j, i, length, periodic, rq)
            if r >= rmax or r == 0.0:                      # the pairs _jac_count counted
                continue
            F = gradient_factor(kid, c, h, rmax, r, dim)
            s = -m[i] * F / rho0                     # grad_i W_ij = F r_ij = -F r_ji
            for d in range(dim):
                jcol[p] = i * dim + d
                jval[p] = s * rq[d]
                p += 1


def jacobian(nf, kernel, h, nl, m, rho0, dim, nc=None):
    """J = d sigma / d r as a scipy.sparse.csr_matrix (nc, nf * dim), units 1/m.

    Rows: the constraints (nc, default nf: fluid; N when walls carry constraints);
    columns: the moving (fluid) coordinates.
    """
    nc = nf if nc is None else nc
    counts = np.empty(nc, dtype=np.int64)
    geo = nl.geometry()
    _jac_count(nc, nf, h, kernel.support, nl.offsets, nl.indices, *geo, dim, counts)
    jptr = np.zeros(nc + 1, dtype=np.int64)
    np.cumsum(counts, out=jptr[1:])
    nnz = int(jptr[-1])
    jcol = np.empty(nnz, dtype=np.int64)
    jval = np.empty(nnz)
    g = np.empty((nf, dim))
    _self_grad(nf, kernel.kid, h, kernel.support, dim, nl.offsets, nl.indices, *geo, m, rho0, g)
    _jac_fill(nc, nf, kernel.kid, h, kernel.support, dim, nl.offsets, nl.indices, *geo, m, rho0, g,
              jptr, jcol, jval)
    J = sp.csr_matrix((jval, jcol, jptr), shape=(nc, nf * dim))
    J.sort_indices()
    return J


@njit(cache=True, parallel=True)
def jt_lam(nf, kid, h, support, dim, offsets, indices, x, length, periodic, m, rho0, lam, out):
    """out[i] = (J^T lam)_i = sum_j lam_j grad_i sigma_j, (nf, dim), gather over row i.

    (J^T lam)_i = (1/rho0) sum_k (lam_i m_k + lam_k m_i) F_ik r_ik over the moving rows
    i < nf; ``lam`` covers the constraint rows (fluid, then walls when they are
    constraints; lam_k = 0 beyond): the pair form of consph.sph.pairs.constraint_force times -m_i.
    """
    c = norm(kid, dim, h) / h
    rmax = support * h
    scratch = np.empty((nf, dim))
    for i in prange(nf):
        rq = scratch[i]
        for d in range(dim):
            out[i, d] = 0.0
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            F = gradient_factor(kid, c, h, rmax, pair_vector(x, i, k, length, periodic, rq), dim)
            if F == 0.0:
                continue
            s = lam[i] * m[k]
            if k < lam.size:                      # wall rows carry multipliers when they are constraints
                s += lam[k] * m[i]
            s *= F / rho0
            for d in range(dim):
                out[i, d] += s * rq[d]


@njit(cache=True, parallel=True)
def j_u(nf, kid, h, support, dim, offsets, indices, x, length, periodic, m, rho0, u, out):
    """out[j] = (J u)_j = (1/rho0) sum_k m_k F_jk r_jk . (u_j - u_k), (nf,).

    ``nf`` constraint rows (fluid, then walls when they are constraints).  ``u`` is
    (n_fluid, dim) (walls held still: u_k = 0) or (N, dim) with the wall rows'
    velocities, so that J v = d sigma / dt includes moving walls.
    """
    c = norm(kid, dim, h) / h
    rmax = support * h
    nd = len(length)
    nu = u.shape[0]
    for j in prange(nf):
        xa0 = x[j, 0]
        xa1 = x[j, 1] if nd > 1 else 0.0
        xa2 = x[j, 2] if nd > 2 else 0.0
        own = j < nu
        u0 = u[j, 0] if own else 0.0
        u1 = u[j, 1] if (nd > 1 and own) else 0.0
        u2 = u[j, 2] if (nd > 2 and own) else 0.0
        s = 0.0
        for q in range(offsets[j], offsets[j + 1]):
            k = indices[q]
            r0, r1, r2, rsq = pair_components(xa0, xa1, xa2, x, k, length, periodic)
            F = gradient_factor(kid, c, h, rmax, np.sqrt(rsq), dim)
            if F == 0.0:
                continue
            s += _ju_pair(m[k] * F, r0, r1, r2, u, k, u0, u1, u2, nd)
        out[j] = s / rho0


@njit(cache=True, inline="always")
def _relative_velocity(u, k, u0, u1, u2, nd):
    """(u_j - u_k) component by component, for row j's velocity ``u0 .. u2`` and u_k = 0 for k beyond u's rows
    (walls held still); components beyond ``nd`` are 0."""
    d0 = u0
    d1 = u1
    d2 = u2
    if k < u.shape[0]:
        d0 -= u[k, 0]
        if nd > 1:
            d1 -= u[k, 1]
        if nd > 2:
            d2 -= u[k, 2]
    return d0, d1, d2


@njit(cache=True, inline="always")
def _ju_pair(mF, r0, r1, r2, u, k, u0, u1, u2, nd):
    """m_k F_jk r_jk . (u_j - u_k) for ``mF`` = m_k F_jk and row j's velocity ``u0 .. u2`` (u_k = 0 for k beyond
    u's rows): the pair term of :func:`j_u`, shared with the operator's fill (the same bits)."""
    d0, d1, d2 = _relative_velocity(u, k, u0, u1, u2, nd)
    du = 0.0
    du += r0 * d0
    if nd > 1:
        du += r1 * d1
    if nd > 2:
        du += r2 * d2
    return mF * du


# ---------------------------------------------------------------------------------------
# pair gradients: the kernel evaluated once per operator, the products then multiply-add only
# ---------------------------------------------------------------------------------------

@njit(cache=True, parallel=True)
def _pair_scan(nc, kid, h, support, dim, offsets, indices, x, length, periodic, rho0, fill, counts, gptr, gidx,
               gvec, nmove, m, coef, diag, u, ju, held):
    """The pairs within the support (0 < r < rmax) of rows 0 .. nc-1: their number into ``counts``
    (``fill`` False), or their G_jk from ``gptr[j]`` on (``fill`` True) and then row j's entry of the
    diagonal of coef J M^-1 J^T (:func:`_diag_row`, while the row is in cache), and with ``ju`` (nc,) not empty
    ju[j] = (J u)_j for the velocities ``u`` (:func:`j_u`'s sum, the same bits); one function for both passes
    (one compilation).  Rows j >= ``held`` skip their columns k >= held (walls held still: see
    :func:`pair_gradients`)."""
    c = norm(kid, dim, h) / h
    rmax = support * h
    nd = len(length)
    with_ju = fill and ju.size > 0
    for j in prange(nc):
        xa0 = x[j, 0]
        xa1 = x[j, 1] if nd > 1 else 0.0
        xa2 = x[j, 2] if nd > 2 else 0.0
        own = with_ju and j < u.shape[0]
        u0 = u[j, 0] if own else 0.0
        u1 = u[j, 1] if (nd > 1 and own) else 0.0
        u2 = u[j, 2] if (nd > 2 and own) else 0.0
        s = 0.0
        cnt = 0
        p = gptr[j] if fill else 0
        wall_row = j >= held
        for q in range(offsets[j], offsets[j + 1]):
            k = indices[q]
            if wall_row and k >= held:
                continue
            r0, r1, r2, rsq = pair_components(xa0, xa1, xa2, x, k, length, periodic)
            r = np.sqrt(rsq)
            if r >= rmax or r == 0.0:
                continue
            if not fill:
                cnt += 1
                continue
            F = gradient_factor(kid, c, h, rmax, r, dim)
            gidx[p] = k
            gvec[p, 0] = F * r0 / rho0
            if nd > 1:
                gvec[p, 1] = F * r1 / rho0
            if nd > 2:
                gvec[p, 2] = F * r2 / rho0
            p += 1
            if with_ju and F != 0.0:                   # (j_u's pairs: F != 0)
                s += _ju_pair(m[k] * F, r0, r1, r2, u, k, u0, u1, u2, nd)
        if not fill:
            counts[j] = cnt
        else:
            diag[j] = _diag_row(j, nmove, gptr, gidx, gvec, m, coef)
            if with_ju:
                ju[j] = s / rho0


def pair_gradients(nc, kernel, h, nl, rho0, dim, m, coef, nmove, counts=None, ju=None, held=None):
    """The pairs within the kernel support of the first ``nc`` rows and their
    G_jk = (1/rho0) grad_j W_jk = (1/rho0) F_jk r_jk (1/(m^(dim+1)), per unit mass):
    (gptr (nc+1,), gidx (npairs,), gvec (npairs, dim), diag (nc,)).  grad_k sigma_j = -m_k G_jk (k != j),
    grad_j sigma_j = sum_k m_k G_jk.  ``diag``: the diagonal of coef J M^-1 J^T with masses ``m`` (kg) and
    ``nmove`` moving rows.  ``counts`` (nc,): the rows' pair numbers at these positions, from
    :func:`density`; None: counted here.  ``ju`` = (u, out): also out (nc,) = J u, the bits of :func:`j_u`,
    from the same pass (the kernel derivative evaluated once for both).  ``held`` (None: every pair): rows
    j >= held store no columns k >= held.  With ``held`` = nmove and every wall at rest (no velocity, ever)
    those pairs of two walls held still are exact zeros in every use of G (J u, the diagonal, M^-1 J^T,
    the Schwarz blocks): most of a 3D operator's wall rows' entries."""
    gptr = np.zeros(nc + 1, dtype=np.int64)
    held = _ALL if held is None else int(held)
    diag = np.empty(nc)
    args = (nc, kernel.kid, h, kernel.support, dim, nl.offsets, nl.indices, *nl.geometry(), rho0)
    u, out = (np.empty((0, dim)), np.empty(0)) if ju is None else ju
    if counts is None:
        counts = np.empty(nc, dtype=np.int64)
        _pair_scan(*args, False, counts, gptr, np.empty(0, np.int32), np.empty((0, dim)), nmove, m, coef, diag, u,
                   np.empty(0), held)
    np.cumsum(counts, out=gptr[1:])
    gidx = np.empty(int(gptr[-1]), dtype=np.int32)      # 4 bytes: the products stream it every sweep
    gvec = np.empty((int(gptr[-1]), dim))
    _pair_scan(*args, True, counts, gptr, gidx, gvec, nmove, m, coef, diag, u, out, held)
    return gptr, gidx, gvec, diag


@njit(cache=True, inline="always")
def _diag_row(j, nmove, gptr, gidx, gvec, m, coef):
    """Row j of the diagonal of coef J M^-1 J^T from the pair gradients: coef (|grad_j sigma_j|^2 / m_j
    + sum_k m_k |G_jk|^2) (k over the moving neighbours)."""
    dim = gvec.shape[1]
    s = 0.0
    sg = 0.0
    for d in range(dim):
        g = 0.0
        for q in range(gptr[j], gptr[j + 1]):
            g += m[gidx[q]] * gvec[q, d]
        sg += g * g
    if j < nmove:
        s = sg / m[j]
    for q in range(gptr[j], gptr[j + 1]):
        k = gidx[q]
        if k < nmove:
            g2 = 0.0
            for d in range(dim):
                g2 += gvec[q, d] * gvec[q, d]
            s += m[k] * g2
    return coef * s


@njit(cache=True, parallel=True)
def minv_jt_pairs(nmove, nc, gptr, gidx, gvec, m, lam, out):
    """out[i] = (1/m_i) (J^T lam)_i = (1/m_i) sum_k (lam_i m_k + lam_k m_i) G_ik, i < nmove
    (lam_k = 0 for k >= nc); the pair form of :func:`jt_lam`, divided by m_i.  dim 1 to 3
    (scalar accumulators, faster than a loop over d: docs/decisions.md, 'Pair gradients')."""
    dim = gvec.shape[1]
    for i in prange(nmove):
        li = lam[i]
        mi = m[i]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for q in range(gptr[i], gptr[i + 1]):
            k = gidx[q]
            s = li * m[k]
            if k < nc:
                s += lam[k] * mi
            a0 += s * gvec[q, 0]
            if dim > 1:
                a1 += s * gvec[q, 1]
            if dim > 2:
                a2 += s * gvec[q, 2]
        out[i, 0] = a0 / mi
        if dim > 1:
            out[i, 1] = a1 / mi
        if dim > 2:
            out[i, 2] = a2 / mi


@njit(cache=True, parallel=True)
def j_pairs(nc, nmove, gptr, gidx, gvec, m, u, out):
    """out[j] = (J u)_j = sum_k m_k G_jk . (u_j - u_k); :func:`j_u` from the pairs.

    ``u`` (n, dim): u_k = 0 for k >= n, so (nmove, dim) holds the walls still and (N, dim)
    carries the wall rows' velocities (moving walls).  A row j >= n skips its columns k >= n: u_j = u_k = 0
    makes their term an exact zero, and adding a zero to s (which starts at +0.0, so is never -0.0) leaves
    s's bits as they are (the wall rows' wall-wall pairs are most of a 3D operator's)."""
    dim = gvec.shape[1]
    nu = u.shape[0]
    for j in prange(nc):
        u0 = u[j, 0] if j < nu else 0.0
        u1 = u[j, 1] if (dim > 1 and j < nu) else 0.0
        u2 = u[j, 2] if (dim > 2 and j < nu) else 0.0
        held = j >= nu
        s = 0.0
        for q in range(gptr[j], gptr[j + 1]):
            k = gidx[q]
            if held and k >= nu:
                continue
            d0, d1, d2 = _relative_velocity(u, k, u0, u1, u2, dim)
            du = gvec[q, 0] * d0
            if dim > 1:
                du += gvec[q, 1] * d1
            if dim > 2:
                du += gvec[q, 2] * d2
            s += m[k] * du
        out[j] = s
