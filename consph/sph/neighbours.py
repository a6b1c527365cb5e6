"""Fixed-radius neighbour search on a background cell grid; no physics here.

Positions, a box, its periodic axes and a cutoff go in; neighbour lists in CSR form
come out: ``offsets`` (N + 1, int64), ``indices`` (nnz, int32), ``rij`` = x_i - x_j
(nnz x dim, minimum image on periodic axes) and ``dist`` = |rij| (nnz).  Row i lists
every j != i with |x_i - x_j| <= cutoff; with ``partial_from = n0`` the rows i >= n0
list only the columns j < n0 (index ranges, no physics: a caller whose rows n0 .. N-1
never sum over each other does not store those pairs).

The grid is the seed's linked-cell scheme (CEHINAV-SPH ``Linklist``,
``Max-particle``, ``Num-particle``; Hockney & Eastwood 1988, Sec. 8-4) in its
counting-sort form: each cell's particles are stored contiguously.  Cells are at
least ``cell_size`` wide (default: the cutoff), so a particle's neighbours lie in its
own and the adjacent cells.  An axis with one or two cells, periodic or not, visits
each distinct cell once, so no pair is counted twice.  Periodic lengths must be at
least twice the cutoff, so that the minimum image is the only image in range.

:class:`VerletList` adds a skin (Verlet 1967): the list is built with cutoff + skin
and only refreshed (rij, dist recomputed) until some particle has moved more than
skin / 2, when it is rebuilt.

Rows are filled in parallel, each thread writing only its own rows (gather), so the
lists are identical for any thread count.

References
----------
- Hockney, R.W. & Eastwood, J.W. (1988), Computer Simulation Using Particles, IOP.
- Verlet, L. (1967), Computer "experiments" on classical fluids, Phys. Rev. 159, 98.
"""
from dataclasses import dataclass

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from consph.errors import ParameterError, check_range


class NeighbourList:
    """CSR neighbour lists: see the module docstring for shapes.

    ``rij`` and ``dist`` are refreshed lazily: :class:`VerletList` marks them stale
    with the positions they must follow, and the first access recomputes them.  A
    loop that computes pair vectors from positions itself (:func:`pair_delta`, as
    RATES does) never pays for the refresh.
    """

    def __init__(self, offsets, indices, cutoff, dim, split=None, split_at=None):
        self.offsets, self.indices, self.cutoff, self.dim = offsets, indices, cutoff, dim
        self.split = offsets[1:].copy() if split is None else split   # (N,) each row's first column >= split_at
        # the column index ``split`` is at: N for the rows' ends (no split), None where not known
        self.split_at = offsets.size - 1 if split is None else split_at
        self._rij = self._dist = None          # allocated on first access: the schemes' loops never read them
        self._stale = None
        self._follows = None                   # (x, box): the positions the lists were last given

    def geometry(self):
        """(x (N, dim), :func:`images` of the box) of the positions the lists follow: what a pair loop needs
        to compute r_ij itself with :func:`pair_delta`."""
        x, box = self._follows
        return x, images(box)

    def split_lists(self, n_s):
        """These lists with ``split`` at n_s (each row's columns below n_s, then the others): the lists themselves
        where they are (built with ``split_at`` = n_s, or unsplit with n_s >= N), else a copy partitioned at n_s
        (a stable partition, following the same positions): what a loop over the two ranges needs."""
        n = self.offsets.size - 1
        n_s = min(int(n_s), n)
        if self.split_at == n_s:
            return self
        split = np.empty(n, dtype=np.int64)
        out = np.empty_like(self.indices)
        _partition(self.offsets, self.indices, n_s, out, split)
        nl = NeighbourList(self.offsets, out, self.cutoff, self.dim, split, n_s)
        if self._follows is not None:
            nl.mark_stale(*self._follows)
        return nl

    @property
    def nnz(self):
        return self.indices.size

    def mark_stale(self, x, box):
        self._stale = self._follows = (x, box)

    def _fresh(self):
        if self._rij is None:
            self._rij, self._dist = np.empty((self.nnz, self.dim)), np.empty(self.nnz)
        if self._stale is not None:
            x, box = self._stale
            self._stale = None
            _refresh(x, box.length, box.periodic, self.offsets, self.indices, self._rij, self._dist)

    @property
    def rij(self):
        self._fresh()
        return self._rij

    @property
    def dist(self):
        self._fresh()
        return self._dist


@dataclass(frozen=True)
class Box:
    """Axis-aligned domain [lo, hi) with a periodic flag per axis (metres)."""
    lo: np.ndarray
    hi: np.ndarray
    periodic: np.ndarray

    @staticmethod
    def make(lo, hi, periodic):
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        periodic = np.asarray(periodic, dtype=np.bool_)
        if not (lo.shape == hi.shape == periodic.shape and lo.ndim == 1 and 1 <= lo.size <= 3):
            raise ParameterError("box", (lo.tolist(), hi.tolist()), "lo, hi, periodic of equal length 1-3")
        for a in range(lo.size):
            if not hi[a] > lo[a]:
                raise ParameterError(f"box.hi[{a}]", float(hi[a]), f"> box.lo[{a}] = {lo[a]}")
        return Box(lo, hi, periodic)

    @property
    def dim(self):
        return self.lo.size

    @property
    def length(self):
        return self.hi - self.lo


@njit(cache=True)
def _cells(x, lo, length, periodic, cell_size):
    """Cells per axis (dim,) of at least ``cell_size``, and the row-major cell of every particle (N,)."""
    dim = x.shape[1]
    nc = np.ones(dim, dtype=np.int64)
    for a in range(dim):
        nc[a] = max(1, int(length[a] / cell_size))
    n = x.shape[0]
    cell_of = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = 0
        for a in range(dim):
            u = x[i, a] - lo[a]
            if periodic[a]:
                u %= length[a]                    # any image of a periodic position
            k = int(u / length[a] * nc[a])
            k = min(max(k, 0), nc[a] - 1)
            c = c * nc[a] + k
        cell_of[i] = c
    return nc, cell_of


@njit(cache=True)
def _grid(x, lo, length, periodic, cell_size):
    dim = x.shape[1]
    nc, cell_of = _cells(x, lo, length, periodic, cell_size)
    ncell = 1
    for a in range(dim):
        ncell *= nc[a]
    n = x.shape[0]
    # counting sort: particles of cell c are order[start[c]:start[c + 1]]
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        start[cell_of[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    # the distinct adjacent cells of every cell (3^dim at most)
    nadj = 3 ** dim
    adj = np.full((ncell, nadj), -1, dtype=np.int64)
    coord = np.empty(dim, dtype=np.int64)
    for c in range(ncell):
        if start[c + 1] == start[c]:
            continue                              # empty: no row asks for its neighbours
        r = c
        for a in range(dim - 1, -1, -1):
            coord[a] = r % nc[a]
            r //= nc[a]
        cnt = 0
        for k in range(nadj):
            code, cc, ok = k, 0, True
            for a in range(dim):
                off = code % 3 - 1
                code //= 3
                ca = coord[a] + off
                if periodic[a]:
                    # one cell: only off = 0; two cells: off = -1 and +1 are the same cell
                    if (nc[a] == 1 and off != 0) or (nc[a] == 2 and off == -1):
                        ok = False
                    ca %= nc[a]
                elif ca < 0 or ca >= nc[a]:
                    ok = False
                cc = cc * nc[a] + ca
            if ok:
                adj[c, cnt] = cc
                cnt += 1
    return cell_of, start, order, adj


@njit(cache=True, inline="always")
def minimum_image(d, length, periodic, a):
    """Minimum image of the coordinate difference ``d`` along axis ``a`` (``length``, ``periodic``: arrays or
    tuples; rint only when |d| > L/2: the same bits)."""
    if periodic[a] and abs(d) > 0.5 * length[a]:
        return d - length[a] * np.rint(d / length[a])
    return d


def images(box):
    """The box as a pair loop takes it: per axis its length (m) where the axis is periodic, None where it is
    not (a tuple of dim entries).  numba compiles one loop per pattern, in which :func:`wrap` of an open
    axis is the identity and that of a periodic one branch-free: no flag is tested per pair."""
    return tuple(float(box.length[a]) if box.periodic[a] else None for a in range(box.dim))


def wrap(d, L):
    """Minimum image of the coordinate difference ``d`` on an axis of period ``L`` (m), or ``d`` itself
    where ``L`` is None (an open axis); jitted code only (see the overload below)."""
    raise NotImplementedError("consph.sph.neighbours.wrap is for jitted code")


@overload(wrap, inline="always")
def _wrap(d, L):
    if isinstance(L, types.NoneType):
        return lambda d, L: d
    # d - L rint(d / L): d itself (exactly: rint gives +-0) for |d| <= L/2, so no test is needed
    return lambda d, L: d - L * np.rint(d * (1.0 / L))


@njit(cache=True, inline="always")
def pair_delta(xa0, xa1, xa2, x, b, images):
    """(r0, r1, r2, |r|^2) of r = x_a - x_b (minimum image) for row a's coordinates ``xa0 .. xa2`` (0 beyond
    dim) and row ``b`` of ``x``; ``images`` from :func:`images` (dim = len(images), a compile-time constant,
    so the loops keep r in registers and an open axis costs no image test)."""
    dim = len(images)
    im = images + (None, None)                     # axes beyond dim typed too (their branches fold away)
    r0 = wrap(xa0 - x[b, 0], im[0])
    rsq = r0 * r0
    r1 = r2 = 0.0
    if dim > 1:
        r1 = wrap(xa1 - x[b, 1], im[1])
        rsq += r1 * r1
    if dim > 2:
        r2 = wrap(xa2 - x[b, 2], im[2])
        rsq += r2 * r2
    return r0, r1, r2, rsq


@njit(cache=True)
def _gather(x, order, xs):
    """xs[s] = x[order[s]]: positions in cell order, so a cell's particles are contiguous (a copy: serial)."""
    for s in range(order.size):
        for a in range(x.shape[1]):
            xs[s, a] = x[order[s], a]


@njit(cache=True, parallel=True)
def _pairs(x, xs, images, cutoff2, cell_of, start, order, adj, n0, fill, counts, offsets, indices):
    """Row i's neighbours within the cutoff, from its own and the adjacent cells (rows i >= n0: only
    j < n0): their number into ``counts``, and with ``fill`` their indices into
    ``indices[offsets[i]:offsets[i + 1]]``, as many as fit (exact offsets: all; a capacity: the count
    tells whether they did).  One function for every pass of the build (one compilation: a parallel
    loop costs about 2 s).  A cell lists its particles in increasing index, so a row i >= n0 stops at
    the first j >= n0 of each cell; the rows are visited in cell order (each row's result is the same)."""
    n, dim = x.shape
    for t in prange(n):
        i = order[t]
        cnt = 0
        p = offsets[i] if fill else 0
        pend = offsets[i + 1] if fill else 0
        jmax = n0 if i >= n0 else n
        xi0 = x[i, 0]
        xi1 = x[i, 1] if dim > 1 else 0.0
        xi2 = x[i, 2] if dim > 2 else 0.0
        for k in range(adj.shape[1]):
            c = adj[cell_of[i], k]
            if c < 0:
                break
            for s in range(start[c], start[c + 1]):
                j = order[s]
                if j >= jmax:
                    break
                r2 = pair_delta(xi0, xi1, xi2, xs, s, images)[3]     # an open axis: no image taken
                if r2 <= cutoff2 and j != i:
                    if fill and p < pend:
                        indices[p] = j
                        p += 1
                    cnt += 1
        counts[i] = cnt


@njit(cache=True)
def _compact(counts, cap_off, buf, offsets):
    """Move row i's entries from ``buf[cap_off[i]:]`` down to ``buf[offsets[i]:]``, rows in increasing order
    (offsets[i] <= cap_off[i] when every row fit its capacity, so nothing not yet moved is overwritten)."""
    for i in range(counts.size):
        src, dst = cap_off[i], offsets[i]
        if src != dst:
            for k in range(counts[i]):
                buf[dst + k] = buf[src + k]


@njit(cache=True, parallel=True)
def _partition(offsets, indices, n_split, out, split):
    """Row i's columns below ``n_split`` first, then the others, each group in its order (a stable
    partition), into ``out``; ``split[i]`` the position of row i's first column >= n_split."""
    for i in prange(offsets.size - 1):
        k = offsets[i]
        for p in range(offsets[i], offsets[i + 1]):
            if indices[p] < n_split:
                out[k] = indices[p]
                k += 1
        split[i] = k
        for p in range(offsets[i], offsets[i + 1]):
            if indices[p] >= n_split:
                out[k] = indices[p]
                k += 1


@njit(cache=True, parallel=True)
def _refresh(x, length, periodic, offsets, indices, rij, dist):
    n, dim = x.shape
    for i in prange(n):
        for p in range(offsets[i], offsets[i + 1]):
            j = indices[p]
            r2 = 0.0
            for a in range(dim):
                d = minimum_image(x[i, a] - x[j, a], length, periodic, a)
                rij[p, a] = d
                r2 += d * d
            dist[p] = np.sqrt(r2)


def _check_inputs(x, box, cutoff, cell_size):
    if x.ndim != 2 or x.shape[1] != box.dim:
        raise ParameterError("x.shape", x.shape, f"(N, {box.dim})")
    check_range("cutoff", cutoff, 0.0, lo_open=True)
    check_range("cell_size", cell_size, cutoff)
    for a in range(box.dim):
        if box.periodic[a] and box.length[a] < 2.0 * cutoff:
            raise ParameterError(f"box length along periodic axis {a}", float(box.length[a]),
                                 f">= 2 x cutoff = {2.0 * cutoff}")


def build(x, box, cutoff, cell_size=None, partial_from=None, hint=None, split_at=None):
    """Neighbour lists of ``x`` (N x dim, m) within ``cutoff`` (m) in ``box``.

    Positions on periodic axes may be any image; non-periodic axes clamp particles
    outside [lo, hi) into the edge cells (the caller checks the domain);
    ``cell_size`` >= cutoff sets the grid spacing, widened where the grid would have
    more than 2 N cells (its arrays cost 80 B per cell: a 1e-3 dx overlap check on a
    million particles otherwise allocates 1.4 GB); rows from ``partial_from`` on list
    only columns below it (None: every row lists every column).  ``hint`` (N,) int: each
    row's count at the last build (a Verlet rebuild); the rows are then filled in one pass
    into a capacity of 1.25 hint + 8 each and compacted, and only if a row overflowed are
    they counted first.  The lists are the same with or without it.  ``split_at`` = n_s: every row lists
    its columns below n_s first, then the others (a stable partition; ``nl.split`` (N,) the position of
    each row's first column >= n_s), so a loop can sum the two ranges apart without an index test; None:
    the cell order, ``nl.split`` = the rows' ends.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    cutoff = float(cutoff)
    cell_size = cutoff if cell_size is None else float(cell_size)
    _check_inputs(x, box, cutoff, cell_size)
    n = x.shape[0]
    n0 = n if partial_from is None else int(check_range("partial_from", partial_from, 0, n))
    cell_size = max(cell_size, float(np.prod(box.length) / max(2 * n, 1)) ** (1.0 / box.dim))
    cell_of, start, order, adj = _grid(x, box.lo, box.length, box.periodic, cell_size)
    counts = np.empty(n, dtype=np.int64)
    c2 = cutoff * cutoff
    im = images(box)
    xs = np.empty_like(x)
    _gather(x, order, xs)
    offsets = np.zeros(n + 1, dtype=np.int64)
    indices = None
    if hint is not None and len(hint) == n:
        # one pass into a capacity per row, then the rows moved down into place (the count pass saved)
        cap = np.asarray(hint, dtype=np.int64)
        cap = cap + cap // 4 + 8
        cap_off = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(cap, out=cap_off[1:])
        buf = np.empty(int(cap_off[-1]), dtype=np.int32)
        _pairs(x, xs, im, c2, cell_of, start, order, adj, n0, True, counts, cap_off, buf)
        if np.all(counts <= cap):
            np.cumsum(counts, out=offsets[1:])
            _compact(counts, cap_off, buf, offsets)
            indices = buf[:int(offsets[-1])]
        buf = None
    if indices is None:
        indices0 = np.empty(0, dtype=np.int32)
        _pairs(x, xs, im, c2, cell_of, start, order, adj, n0, False, counts, offsets, indices0)
        np.cumsum(counts, out=offsets[1:])
        nnz = int(offsets[-1])
        indices = np.empty(nnz, dtype=np.int32)        # half the bytes of int64: the lists are most of the memory
        _pairs(x, xs, im, c2, cell_of, start, order, adj, n0, True, counts, offsets, indices)
    if split_at is None:
        split = offsets[1:].copy()
        split_at = n
    else:
        split_at = int(check_range("split_at", split_at, 0, n))
        split = np.empty(n, dtype=np.int64)
        out = np.empty_like(indices)
        _partition(offsets, indices, split_at, out, split)
        indices = out
    nl = NeighbourList(offsets, indices, cutoff, x.shape[1], split, split_at)
    nl.mark_stale(x.copy(), box)          # rij, dist computed on first access (RATES never needs them)
    return nl


def keep_order(x, box, cell_size, n0=None):
    """No re-sort (the ordering ``scene``): None."""
    return None


def cell_order(x, box, cell_size, n0=None):
    """A permutation (N,) that sorts rows 0 .. n0-1 and n0 .. N-1 each by cell (row-major cells of at
    least ``cell_size``, m), keeping the order within a cell: ``x[perm]`` lists neighbours close in
    memory, and the two blocks stay where they were."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = x.shape[0]
    n0 = n if n0 is None else int(n0)
    _, cell_of = _cells(x, box.lo, box.length, box.periodic, float(cell_size))
    return _blockwise_sort(cell_of, n0)


def _blockwise_sort(key, n0):
    """The permutation that sorts rows 0 .. n0-1 and n0 .. N-1 each by ``key`` (stable), the blocks in place."""
    return np.concatenate([np.argsort(key[:n0], kind="stable"), n0 + np.argsort(key[n0:], kind="stable")])


def morton_order(x, box, cell_size, n0=None):
    """A permutation (N,) that sorts rows 0 .. n0-1 and n0 .. N-1 each along the Z-order (Morton) curve of
    cells of ``cell_size`` / 4 (m; about dx for a list radius of 3 dx), keeping the order within a cell:
    rows close on the curve are close in space in every direction, so a row's neighbours are close in
    memory and consecutive rows see alike neighbour lists (Warren & Salmon 1993; the two blocks stay
    where they were).

    Reference: Warren, M.S. & Salmon, J.K. (1993), A parallel hashed oct-tree N-body algorithm,
    Proc. Supercomputing '93, 12-21.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    n, dim = x.shape
    n0 = n if n0 is None else int(n0)
    bits = 63 // dim                               # bits per axis of a 63-bit key
    c = 0.25 * float(cell_size)
    key = np.zeros(n, dtype=np.int64)
    for a in range(dim):
        u = x[:, a] - box.lo[a]
        if box.periodic[a]:
            u = np.mod(u, box.length[a])
        k = np.clip(np.floor(u / c), 0, 2 ** bits - 1).astype(np.int64)
        for b in range(bits):
            key |= ((k >> b) & 1) << (b * dim + a)
    return _blockwise_sort(key, n0)


def refresh(nl, x, box):
    """Recompute ``nl.rij`` and ``nl.dist`` in place for new positions ``x``."""
    nl._stale = None
    nl._follows = (x, box)
    if nl._rij is None:
        nl._rij, nl._dist = np.empty((nl.nnz, nl.dim)), np.empty(nl.nnz)
    _refresh(x, box.length, box.periodic, nl.offsets, nl.indices, nl._rij, nl._dist)
    return nl


@njit(cache=True)
def _max_disp2(x, x0, length, periodic):
    m = 0.0
    for i in range(x.shape[0]):
        r2 = 0.0
        for a in range(x.shape[1]):
            d = minimum_image(x[i, a] - x0[i, a], length, periodic, a)
            r2 += d * d
        m = max(m, r2)
    return m


class VerletList:
    """Neighbour lists within ``radius`` kept valid with a skin (see module docstring).

    Parameters
    ----------
    box : Box
    radius : float
        Interaction radius (m), e.g. the kernel support.
    skin : float
        Extra list radius (m), >= 0.  0 rebuilds every call.
    partial_from : int or None
        Rows from this index on list only the columns below it (see :func:`build`).
    split_at : int or None
        Every row lists its columns below this index first (see :func:`build`).
    """

    def __init__(self, box, radius, skin, partial_from=None, split_at=None):
        self.box = box
        self.partial_from = partial_from
        self.split_at = split_at
        self.radius = check_range("radius", float(radius), 0.0, lo_open=True)
        self.skin = check_range("skin", float(skin), 0.0)
        self.nl = None
        self._x0 = None
        self._hint = None
        self.n_builds = 0

    def permute(self, perm):
        """The rows were re-sorted (row r is old row ``perm[r]``) before a rebuild: the rebuild's per-row
        capacities follow them (the lists themselves are rebuilt from the positions)."""
        if self.nl is not None and self.nl.offsets.size == len(perm) + 1:
            self._hint = np.diff(self.nl.offsets)[perm]

    def due(self, x):
        """Whether :meth:`update` with positions ``x`` rebuilds the lists."""
        return (self.nl is None or self._x0.shape != x.shape or self.skin == 0.0
                or _max_disp2(x, self._x0, self.box.length, self.box.periodic) > (0.5 * self.skin) ** 2)

    def update(self, x, due=None):
        """Lists valid for positions ``x``: rebuilt if needed (``due``, when the caller asked already),
        else refreshed."""
        if self.due(x) if due is None else due:
            # each row's count at the last build: the capacity of the one-pass rebuild (rows keep their index
            # between builds; a re-sort permutes the hint with them, :meth:`permute`)
            hint = self._hint
            if hint is None and self.nl is not None and self.nl.offsets.size == x.shape[0] + 1:
                hint = np.diff(self.nl.offsets)
            self._hint = None
            self.nl = None                # the old lists go before the new ones are built: half the peak
            self.nl = build(x, self.box, self.radius + self.skin, partial_from=self.partial_from, hint=hint,
                            split_at=self.split_at)
            self._x0 = x.copy()
            self.n_builds += 1
        else:
            self.nl.mark_stale(x, self.box)
        return self.nl

    # --- checkpoint / restart (consph.run.checkpoint) ----------------------------------
    def state(self):
        """What rebuilds the same lists: positions of the last build (N x dim, m) or None, and the build count."""
        return (None if self._x0 is None else self._x0.copy()), self.n_builds

    def restore(self, x0, n_builds, x):
        """Rebuild from the positions ``x0`` of the last build, then follow positions ``x``.

        The CSR order (and so every neighbour sum's rounding) is a function of the
        positions at build time, and the next rebuild is decided by the displacement
        since then, so a restarted run sums in the same order as an uninterrupted one.
        """
        self.nl, self._x0, self._hint = None, None, None
        if x0 is not None:
            self._x0 = np.array(x0, dtype=np.float64, copy=True)
            self.nl = build(self._x0, self.box, self.radius + self.skin, partial_from=self.partial_from,
                            split_at=self.split_at)
            self.nl.mark_stale(x, self.box)
        self.n_builds = int(n_builds)
