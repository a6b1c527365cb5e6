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
identical bits.  The pair passes take the kernel and the box compiled in (``Kernel.tag``, the
lists' :func:`consph.sph.neighbours.images`) and are compiled with
:data:`consph.sph.loops.PAIR_LOOP`: their sums over a row run in vector lanes, branch-free (the
kernel is 0 beyond the support; the pairs counted or stored within it, 0 < r < support h, are an
integer select, :func:`_within`).  The stores of the Jacobian and of the pair gradients stay
scalar (a compacting store per pair); every other loop vectorises.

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

from consph.sph.kernels import gradient_factor, kernel_id, norm, w_q
from consph.sph.loops import PAIR_LOOP, over_rows
from consph.sph.neighbours import pair_delta

_ALL = 2 ** 62          # ``held`` of none: every pair kept
_NO_COUNTS = np.empty(0, dtype=np.int64)


@njit(cache=True, inline="always")
def _within(r, rmax):
    """Whether a pair at distance ``r`` is one of the stored pairs within the support, 0 < r < rmax: the one
    rule of every count and every store (the summation density's counts, the Jacobian, the pair gradients)."""
    return (r > 0.0) & (r < rmax)


@njit(**PAIR_LOOP)
def _density(lo, hi, nr, tag, h, rmax, offsets, indices, x, images, m, out, counts, held):
    """out[j] = sum_k m_k W_jk (self term included), rows j < nr, every column; with ``counts`` not empty also
    the row's number of pairs within the support (:func:`_within`), rows j >= held counting no columns k >= held
    (:func:`pair_gradients`' rule), as an integer select: the lists need no split."""
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h)
    inv_h = 1.0 / h
    w0 = w_q(kid, 0.0, dim)
    count = counts.size > 0
    for j in range(lo, hi):
        xa0, xa1, xa2 = x[j, 0], x[j, 1] if dim > 1 else 0.0, x[j, 2] if dim > 2 else 0.0
        limit = held if j >= held else _ALL
        s = m[j] * w0
        cnt = 0
        for q in range(offsets[j], offsets[j + 1]):
            k = indices[q]
            r = np.sqrt(pair_delta(xa0, xa1, xa2, x, k, images)[3])
            s += m[k] * w_q(kid, r * inv_h, dim)                  # 0 beyond the support
            cnt += _within(r, rmax) & (k < limit)
        out[j] = c * s
        if count:
            counts[j] = cnt


def density(nf, kernel, h, nl, m, dim, out=None, counts=None, held=None):
    """Summation density (kg/m^3) of the fluid rows, (nf,), self term included; with ``counts`` (nf,) int64
    also each row's number of pairs with 0 < r < support (what :func:`pair_gradients` stores for the same
    positions and the same ``held``: given to it, it skips its counting pass)."""
    out = np.empty(nf) if out is None else out
    x, im = nl.geometry()
    assert len(im) == dim
    over_rows(_density, 0, nf, nf, kernel.tag, h, kernel.support * h, nl.offsets, nl.indices, x, im, m, out,
             _NO_COUNTS if counts is None else counts, _ALL if held is None else int(held))
    return out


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


@njit(**PAIR_LOOP)
def _self_grad(lo, hi, nr, tag, h, offsets, indices, x, images, m, rho0, g):
    """g[j] = grad_j sigma_j = (1/rho0) sum_k m_k F_jk r_jk, (nr, dim), every column."""
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h) / h
    inv_h = 1.0 / h
    irho0 = 1.0 / rho0
    for j in range(lo, hi):
        xa0, xa1, xa2 = x[j, 0], x[j, 1] if dim > 1 else 0.0, x[j, 2] if dim > 2 else 0.0
        s0 = s1 = s2 = 0.0
        for q in range(offsets[j], offsets[j + 1]):
            k = indices[q]
            r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, k, images)
            r = np.sqrt(rsq)
            inv_r = 1.0 / r if r > 0.0 else 0.0
            mF = m[k] * gradient_factor(kid, c, inv_h, r, inv_r, dim)
            s0 += mF * r0
            if dim > 1:
                s1 += mF * r1
            if dim > 2:
                s2 += mF * r2
        g[j, 0] = s0 * irho0
        if dim > 1:
            g[j, 1] = s1 * irho0
        if dim > 2:
            g[j, 2] = s2 * irho0


@njit(**PAIR_LOOP)
def _jac_scan(lo, hi, nc, nf, tag, h, rmax, offsets, split, indices, x, images, fluid_first, m, rho0, g, fill, counts,
              jptr, jcol, jval, found):
    """The Jacobian's rows j < nc: with ``fill`` False their entry numbers into ``counts`` (dim per moving j and
    per fluid column within the support), with ``fill`` True row j of J from ``jptr[j]`` on: grad_j sigma_j
    (moving j, from ``g``), then grad_i sigma_j = -(m_i/rho0) F_ji r_ji per fluid column i (:func:`_within`),
    the entries written into ``found[j]`` (the wrapper checks them against the counts).  One function for both
    passes (one compilation, one rule).  ``fluid_first``: the lists are split at nf, so a row's fluid columns
    are offsets[j] .. split[j]; else the whole row, the columns i >= nf left out by an index test."""
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h) / h
    inv_h = 1.0 / h
    irho0 = 1.0 / rho0
    for j in range(lo, hi):
        xa0, xa1, xa2 = x[j, 0], x[j, 1] if dim > 1 else 0.0, x[j, 2] if dim > 2 else 0.0
        qend = split[j] if fluid_first else offsets[j + 1]
        if not fill:
            cnt = 1 if j < nf else 0
            for q in range(offsets[j], qend):
                k = indices[q]
                r = np.sqrt(pair_delta(xa0, xa1, xa2, x, k, images)[3])
                cnt += _within(r, rmax) & (k < nf)
            counts[j] = cnt * dim
            continue
        p = jptr[j]
        pend = jptr[j + 1]
        if j < nf:
            for d in range(dim):
                if p < pend:
                    jcol[p] = j * dim + d
                    jval[p] = g[j, d]
                p += 1
        for q in range(offsets[j], qend):
            # written at p, p moved on past the pairs kept (as :func:`_pair_scan`'s fill: no data-dependent branch)
            i = indices[q]
            r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, i, images)
            r = np.sqrt(rsq)
            inv_r = 1.0 / r if r > 0.0 else 0.0
            s = -m[i] * gradient_factor(kid, c, inv_h, r, inv_r, dim) * irho0   # grad_i W_ij = -F r_ji
            if p + dim <= pend:
                jcol[p] = i * dim
                jval[p] = s * r0
                if dim > 1:
                    jcol[p + 1] = i * dim + 1
                    jval[p + 1] = s * r1
                if dim > 2:
                    jcol[p + 2] = i * dim + 2
                    jval[p + 2] = s * r2
            p += dim * (_within(r, rmax) & (i < nf))
        found[j] = p - jptr[j]


def jacobian(nf, kernel, h, nl, m, rho0, dim, nc=None):
    """J = d sigma / d r as a scipy.sparse.csr_matrix (nc, nf * dim), units 1/m.

    Rows: the constraints (nc, default nf: fluid; N when walls carry constraints);
    columns: the moving (fluid) coordinates.
    """
    nc = nf if nc is None else nc
    x, im = nl.geometry()
    assert len(im) == dim
    args = (nc, nf, kernel.tag, h, kernel.support * h, nl.offsets, nl.split, nl.indices, x, im, nl.split_at == nf,
            m, rho0)
    counts = np.empty(nc, dtype=np.int64)
    found = np.empty(nc, dtype=np.int64)
    g = np.empty((nf, dim))
    over_rows(_jac_scan, 0, nc, *args, g, False, counts, counts, np.empty(0, np.int64), np.empty(0), found)
    jptr = np.zeros(nc + 1, dtype=np.int64)
    np.cumsum(counts, out=jptr[1:])
    nnz = int(jptr[-1])
    jcol = np.empty(nnz, dtype=np.int64)
    jval = np.empty(nnz)
    over_rows(_self_grad, 0, nf, nf, kernel.tag, h, nl.offsets, nl.indices, x, im, m, rho0, g)
    over_rows(_jac_scan, 0, nc, *args, g, True, counts, jptr, jcol, jval, found)
    if not np.array_equal(found, counts):
        raise RuntimeError("jacobian: the fill pass found other pairs than the count pass")
    J = sp.csr_matrix((jval, jcol, jptr), shape=(nc, nf * dim))
    J.sort_indices()
    return J


def _rows(a, n):
    """``a`` (rows, ...) as float64 with n rows at least: zero rows appended (u_k = 0, lam_k = 0 beyond a's rows),
    so a pair loop reads every column's value without an index test."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.shape[0] >= n:
        return a
    out = np.zeros((n,) + a.shape[1:])
    out[:a.shape[0]] = a
    return out


@njit(**PAIR_LOOP)
def _jt_lam(lo, hi, nf, tag, h, offsets, indices, x, images, m, rho0, lam, out):
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h) / h
    inv_h = 1.0 / h
    irho0 = 1.0 / rho0
    for i in range(lo, hi):
        xa0, xa1, xa2 = x[i, 0], x[i, 1] if dim > 1 else 0.0, x[i, 2] if dim > 2 else 0.0
        li, mi = lam[i], m[i]
        s0 = s1 = s2 = 0.0
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, k, images)
            r = np.sqrt(rsq)
            inv_r = 1.0 / r if r > 0.0 else 0.0
            s = (li * m[k] + lam[k] * mi) * gradient_factor(kid, c, inv_h, r, inv_r, dim)
            s0 += s * r0
            if dim > 1:
                s1 += s * r1
            if dim > 2:
                s2 += s * r2
        out[i, 0] = s0 * irho0
        if dim > 1:
            out[i, 1] = s1 * irho0
        if dim > 2:
            out[i, 2] = s2 * irho0


def jt_lam(nf, kernel, h, nl, m, rho0, lam, out):
    """out[i] = (J^T lam)_i = sum_j lam_j grad_i sigma_j, (nf, dim), gather over row i.

    (J^T lam)_i = (1/rho0) sum_k (lam_i m_k + lam_k m_i) F_ik r_ik over the moving rows
    i < nf; ``lam`` covers the constraint rows (fluid, then walls when they are
    constraints; lam_k = 0 beyond): the pair form of consph.sph.pairs.constraint_force times -m_i.
    """
    x, im = nl.geometry()
    over_rows(_jt_lam, 0, nf, nf, kernel.tag, h, nl.offsets, nl.indices, x, im, m, rho0, _rows(lam, x.shape[0]), out)
    return out


@njit(cache=True, inline="always")
def _ju_row(j, kid, c, inv_h, offsets, indices, x, images, m, u):
    """sum_k m_k F_jk r_jk . (u_j - u_k) over row j's columns (``u`` with a row per column: zeros for the walls
    held still): the row of :func:`j_u`, shared with the pair-gradient pass (the same source; each host loop is
    vectorised by LLVM its own way, so the two agree to rounding, not bit for bit)."""
    dim = len(images)
    xa0, xa1, xa2 = x[j, 0], x[j, 1] if dim > 1 else 0.0, x[j, 2] if dim > 2 else 0.0
    u0, u1, u2 = u[j, 0], u[j, 1] if dim > 1 else 0.0, u[j, 2] if dim > 2 else 0.0
    s = 0.0
    for q in range(offsets[j], offsets[j + 1]):
        k = indices[q]
        r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, k, images)
        r = np.sqrt(rsq)
        inv_r = 1.0 / r if r > 0.0 else 0.0
        du = r0 * (u0 - u[k, 0])
        if dim > 1:
            du += r1 * (u1 - u[k, 1])
        if dim > 2:
            du += r2 * (u2 - u[k, 2])
        s += m[k] * gradient_factor(kid, c, inv_h, r, inv_r, dim) * du
    return s


@njit(**PAIR_LOOP)
def _j_u(lo, hi, nc, tag, h, offsets, indices, x, images, m, rho0, u, out):
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h) / h
    inv_h = 1.0 / h
    irho0 = 1.0 / rho0
    for j in range(lo, hi):
        out[j] = _ju_row(j, kid, c, inv_h, offsets, indices, x, images, m, u) * irho0


def j_u(nc, kernel, h, nl, m, rho0, u, out):
    """out[j] = (J u)_j = (1/rho0) sum_k m_k F_jk r_jk . (u_j - u_k), (nc,).

    ``nc`` constraint rows (fluid, then walls when they are constraints).  ``u`` is
    (n_fluid, dim) (walls held still: u_k = 0) or (N, dim) with the wall rows'
    velocities, so that J v = d sigma / dt includes moving walls.
    """
    x, im = nl.geometry()
    over_rows(_j_u, 0, nc, nc, kernel.tag, h, nl.offsets, nl.indices, x, im, m, rho0, _rows(u, x.shape[0]), out)
    return out


# ---------------------------------------------------------------------------------------
# pair gradients: the kernel evaluated once per operator, the products then multiply-add only
# ---------------------------------------------------------------------------------------

@njit(**PAIR_LOOP)
def _pair_scan(lo, hi, nc, tag, h, rmax, offsets, split, indices, x, images, rho0, fill, counts, gptr, gidx, gvec,
               nmove, m, coef, diag, u, ju, held, held_split, found):
    """The pairs within the support (:func:`_within`) of rows 0 .. nc-1: their number into ``counts``
    (``fill`` False), or their G_jk from ``gptr[j]`` on (``fill`` True; how many found into ``found[j]``, which
    the wrapper checks against the counts) and then row j's entry of the diagonal of coef J M^-1 J^T
    (:func:`_diag_row`, while the row is in cache), and with ``ju`` (nc,) not empty ju[j] = (J u)_j for the
    velocities ``u`` (a row per column; :func:`j_u`'s row loop: the same to rounding); one function for both passes
    (one compilation).  Rows j >= ``held`` skip their columns k >= held (walls held still: see
    :func:`pair_gradients`): with ``held_split`` (the lists split at held) they end at split[j], else an index
    test leaves them out."""
    dim = len(images)
    kid = kernel_id(tag)
    c = norm(kid, dim, h) / h
    inv_h = 1.0 / h
    irho0 = 1.0 / rho0
    with_ju = fill and ju.size > 0
    for j in range(lo, hi):
        xa0, xa1, xa2 = x[j, 0], x[j, 1] if dim > 1 else 0.0, x[j, 2] if dim > 2 else 0.0
        wall_row = j >= held
        limit = held if wall_row else _ALL
        qend = split[j] if (wall_row and held_split) else offsets[j + 1]
        if not fill:
            cnt = 0
            for q in range(offsets[j], qend):
                k = indices[q]
                r = np.sqrt(pair_delta(xa0, xa1, xa2, x, k, images)[3])
                cnt += _within(r, rmax) & (k < limit)
            counts[j] = cnt
            continue
        p = gptr[j]
        pend = gptr[j + 1]
        for q in range(offsets[j], qend):
            # every pair is written at p, and p moves on past the pairs kept: no data-dependent branch (a pair
            # left out is overwritten by the next one kept; the row's last slot is written by its last kept pair)
            k = indices[q]
            r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, k, images)
            r = np.sqrt(rsq)
            inv_r = 1.0 / r if r > 0.0 else 0.0
            Fi = gradient_factor(kid, c, inv_h, r, inv_r, dim) * irho0
            if p < pend:
                gidx[p] = k
                gvec[p, 0] = Fi * r0
                if dim > 1:
                    gvec[p, 1] = Fi * r1
                if dim > 2:
                    gvec[p, 2] = Fi * r2
            p += _within(r, rmax) & (k < limit)
        found[j] = p - gptr[j]
        if p == pend:
            diag[j] = _diag_row(j, nmove, gptr, gidx, gvec, m, coef)
        if with_ju:
            ju[j] = _ju_row(j, kid, c, inv_h, offsets, indices, x, images, m, u) * irho0


def pair_gradients(nc, kernel, h, nl, rho0, dim, m, coef, nmove, counts=None, ju=None, held=None):
    """The pairs within the kernel support of the first ``nc`` rows and their
    G_jk = (1/rho0) grad_j W_jk = (1/rho0) F_jk r_jk (1/(m^(dim+1)), per unit mass):
    (gptr (nc+1,), gidx (npairs,), gvec (npairs, dim), diag (nc,)).  grad_k sigma_j = -m_k G_jk (k != j),
    grad_j sigma_j = sum_k m_k G_jk.  ``diag``: the diagonal of coef J M^-1 J^T with masses ``m`` (kg) and
    ``nmove`` moving rows.  ``counts`` (nc,): the rows' pair numbers at these positions, from
    :func:`density`; None: counted here.  ``ju`` = (u, out): also out (nc,) = J u, the bits of :func:`j_u`,
    from the same pass.  ``held`` (None: every pair): rows j >= held store no columns k >= held.  With
    ``held`` = nmove and every wall at rest (no velocity, ever) those pairs of two walls held still are exact
    zeros in every use of G (the diagonal, M^-1 J^T, the Schwarz blocks): most of a 3D operator's wall rows'
    entries."""
    x, im = nl.geometry()
    assert len(im) == dim
    gptr = np.zeros(nc + 1, dtype=np.int64)
    held = _ALL if held is None else int(held)
    diag = np.empty(nc)
    found = np.empty(nc, dtype=np.int64)
    args = (nc, kernel.tag, h, kernel.support * h, nl.offsets, nl.split, nl.indices, x, im, rho0)
    u, out = (np.empty((0, dim)), np.empty(0)) if ju is None else (_rows(ju[0], x.shape[0]), ju[1])
    rule = (held, held < x.shape[0] and nl.split_at == held, found)
    for attempt in range(2):
        if counts is None:
            counts = np.empty(nc, dtype=np.int64)
            over_rows(_pair_scan, 0, nc, *args, False, counts, gptr, np.empty(0, np.int32), np.empty((0, dim)), nmove,
                      m, coef, diag, u, np.empty(0), *rule)
        np.cumsum(counts, out=gptr[1:])
        gidx = np.empty(int(gptr[-1]), dtype=np.int32)      # 4 bytes: the products stream it every sweep
        gvec = np.empty((int(gptr[-1]), dim))
        over_rows(_pair_scan, 0, nc, *args, True, counts, gptr, gidx, gvec, nmove, m, coef, diag, u, out, *rule)
        if np.array_equal(found, counts):
            return gptr, gidx, gvec, diag
        counts = None           # counts taken elsewhere that the fill does not reproduce: counted here, once
    raise RuntimeError("pair_gradients: the fill pass found other pairs than its own count pass")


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
