"""Neighbour search: cell-grid lists against brute force, edge cases, Verlet skin, threads."""
import itertools

import numba
import numpy as np
import pytest

from consph.errors import ParameterError
from consph.sph.neighbours import Box, VerletList, build


def brute_force(x, box, cutoff):
    """Every ordered pair (i, j), i != j, with |x_i - x_j| <= cutoff (minimum image):
    dict (i, j) -> rij, computed with the same floating-point formula as the library."""
    L, per = box.length, box.periodic
    d = x[:, None, :] - x[None, :, :]
    for a in range(box.dim):
        if per[a]:
            d[:, :, a] = d[:, :, a] - L[a] * np.rint(d[:, :, a] / L[a])
    r2 = np.zeros(d.shape[:2])
    for a in range(box.dim):
        r2 += d[:, :, a] * d[:, :, a]
    ok = r2 <= cutoff * cutoff
    np.fill_diagonal(ok, False)
    i, j = np.nonzero(ok)
    return {(int(a), int(b)): d[a, b] for a, b in zip(i, j)}


def check_against_brute_force(nl, x, box, cutoff, exact_set=True):
    n = x.shape[0]
    assert nl.offsets.shape == (n + 1,) and nl.offsets[0] == 0
    assert np.all(np.diff(nl.offsets) >= 0) and nl.offsets[-1] == nl.indices.size
    assert nl.rij.shape == (nl.indices.size, box.dim) and nl.dist.shape == (nl.indices.size,)
    rows = np.repeat(np.arange(n), np.diff(nl.offsets))
    pairs = list(zip(rows.tolist(), nl.indices.tolist()))
    assert len(set(pairs)) == len(pairs), "duplicate pairs"
    assert all(i != j for i, j in pairs), "self pairs"
    ref = brute_force(x, box, cutoff)
    if exact_set:
        assert set(pairs) == set(ref), (f"missing {sorted(set(ref) - set(pairs))[:5]}, "
                                        f"extra {sorted(set(pairs) - set(ref))[:5]}")
    else:
        assert set(ref) <= set(pairs), f"missing {sorted(set(ref) - set(pairs))[:5]}"
    # rij = x_i - x_j (minimum image) and dist = |rij| for every listed pair
    L, per = box.length, box.periodic
    d = x[rows] - x[nl.indices]
    for a in range(box.dim):
        if per[a]:
            d[:, a] -= L[a] * np.rint(d[:, a] / L[a])
    np.testing.assert_allclose(nl.rij, d, rtol=0, atol=1e-14 * max(1.0, float(L.max())))
    np.testing.assert_allclose(nl.dist, np.linalg.norm(d, axis=1), rtol=1e-14, atol=1e-15)
    # antisymmetry: (i, j) listed with rij iff (j, i) listed with -rij
    where = {p: k for k, p in enumerate(pairs)}
    for k, (i, j) in enumerate(pairs):
        if exact_set or (j, i) in where:
            assert np.array_equal(nl.rij[where[(j, i)]], -nl.rij[k])
    return len(ref)


PERIODIC_2D = list(itertools.product((False, True), repeat=2))
PERIODIC_3D = list(itertools.product((False, True), repeat=3))


@pytest.mark.parametrize("periodic", PERIODIC_2D)
@pytest.mark.parametrize("seed", [0, 1])
def test_random_2d(periodic, seed):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-1.0, 1.0, 2)
    length = rng.uniform(0.8, 1.7, 2)
    box = Box.make(lo, lo + length, periodic)
    cutoff = 0.13
    x = lo + rng.uniform(0.0, 1.0, (600, 2)) * length
    nl = build(x, box, cutoff)
    npairs = check_against_brute_force(nl, x, box, cutoff)
    assert npairs > 1000        # the test actually exercises pairs
    # pairs across a periodic face exist iff an axis is periodic
    crosses = np.any(np.abs(x[np.repeat(np.arange(600), np.diff(nl.offsets))] - x[nl.indices]) > cutoff * 1.0001)
    assert crosses == any(periodic)


@pytest.mark.parametrize("periodic", PERIODIC_3D)
def test_random_3d(periodic):
    rng = np.random.default_rng(sum(b << k for k, b in enumerate(periodic)))
    lo = rng.uniform(-1.0, 1.0, 3)
    length = rng.uniform(0.7, 1.1, 3)
    box = Box.make(lo, lo + length, periodic)
    cutoff = 0.17
    x = lo + rng.uniform(0.0, 1.0, (700, 3)) * length
    nl = build(x, box, cutoff)
    assert check_against_brute_force(nl, x, box, cutoff) > 1000


@pytest.mark.parametrize("cell_factor", [1.0, 1.37, 2.5])
def test_cell_size_larger_than_cutoff(cell_factor):
    rng = np.random.default_rng(5)
    box = Box.make([0, 0, 0], [1.0, 1.2, 0.9], [True, False, True])
    cutoff = 0.15
    x = rng.uniform(0.0, 1.0, (500, 3)) * box.length
    nl = build(x, box, cutoff, cell_size=cell_factor * cutoff)
    check_against_brute_force(nl, x, box, cutoff)


@pytest.mark.parametrize("periodic", PERIODIC_2D)
@pytest.mark.parametrize("cutoff", [0.25, 0.1, 0.3])
def test_particles_on_cell_faces_2d(periodic, cutoff):
    """A lattice at exact multiples of the cell size (= cutoff), starting at lo and ending
    at hi: lattice neighbours are exactly the cutoff apart and sit on cell faces."""
    n = 6
    L = n * cutoff
    box = Box.make([0.0, 0.0], [L, L], periodic)
    k = np.arange(n + 1) * cutoff               # includes lo and (for the non-periodic case) hi
    if any(periodic):
        k = k[:-1]                                 # x = hi is the same point as lo on a periodic axis
    x = np.array(list(itertools.product(k, repeat=2)))
    nl = build(x, box, cutoff)
    check_against_brute_force(nl, x, box, cutoff)
    if cutoff == 0.25:  # exactly representable: every lattice point has its axis neighbours
        deg = np.diff(nl.offsets)
        assert deg.max() == 4
        if all(periodic):
            assert np.all(deg == 4)


@pytest.mark.parametrize("periodic", [(False, False, False), (True, True, True), (True, False, True)])
def test_particles_on_cell_faces_3d(periodic):
    cutoff = 0.1
    box = Box.make([-0.2, 0.0, 0.3], [0.3, 0.4, 0.7], periodic)
    nc = np.rint(box.length / cutoff).astype(int)
    axes = [box.lo[a] + np.arange(nc[a] + (0 if periodic[a] else 1)) * cutoff for a in range(3)]
    x = np.array(list(itertools.product(*axes)))
    # and copies shifted by exactly one cutoff diagonally and by half a cell
    x = np.vstack([x, x[: len(x) // 3] + 0.5 * cutoff])
    x = np.minimum(x, box.hi)
    nl = build(x, box, cutoff)
    check_against_brute_force(nl, x, box, cutoff)


def test_position_at_hi_on_periodic_axis():
    """A periodic wrap lo + (x - lo) % L can return exactly hi (x - lo = -1e-17): such a
    particle must still find its neighbours across the face."""
    box = Box.make([0.0, 0.0], [1.0, 1.0], [True, True])
    x = np.array([[1.0, 0.5], [0.05, 0.5], [0.95, 0.5], [0.5, 0.5], [0.5, 1.0], [0.5, 0.02]])
    nl = build(x, box, 0.1)
    check_against_brute_force(nl, x, box, 0.1)
    assert set(nl.indices[nl.offsets[0]:nl.offsets[1]].tolist()) == {1, 2}


@pytest.mark.parametrize("periodic", [(False, False), (True, True)])
def test_dense_cluster(periodic):
    rng = np.random.default_rng(7)
    box = Box.make([0.0, 0.0], [1.0, 1.0], periodic)
    cutoff = 0.1
    cluster = np.array([0.41, 0.93]) + rng.uniform(0.0, 0.05, (400, 2))   # 400 in one cell
    edge = np.array([0.0, 0.99]) + rng.uniform(0.0, 0.01, (50, 2))        # a cluster on a corner
    spread = rng.uniform(0.0, 1.0, (300, 2))
    x = np.vstack([cluster, edge, spread])
    nl = build(x, box, cutoff)
    check_against_brute_force(nl, x, box, cutoff)
    assert np.diff(nl.offsets)[:400].min() >= 399


@pytest.mark.parametrize("length_over_cutoff,cell_size_factor",
                         [(2.0, None), (2.6, None), (2.99, None), (3.0, None), (3.5, None),
                          (2.0, "L"), (2.6, "L"), (3.5, "L")])
@pytest.mark.parametrize("other_periodic", [False, True])
def test_narrow_periodic_axis(length_over_cutoff, cell_size_factor, other_periodic):
    """One or two cells along a periodic axis: every distinct cell visited once."""
    rng = np.random.default_rng(11)
    cutoff = 0.2
    Lx = length_over_cutoff * cutoff
    box = Box.make([0.0, 0.0], [Lx, 1.3], [True, other_periodic])
    x = rng.uniform(0.0, 1.0, (300, 2)) * box.length
    cell_size = Lx if cell_size_factor == "L" else None
    nl = build(x, box, cutoff, cell_size=cell_size)
    check_against_brute_force(nl, x, box, cutoff)


def test_narrow_periodic_3d_one_cell_every_axis():
    rng = np.random.default_rng(12)
    cutoff = 0.2
    box = Box.make([0.0, 0.0, 0.0], [0.45, 0.41, 0.5], [True, True, True])
    x = rng.uniform(0.0, 1.0, (250, 3)) * box.length
    for cs in (None, 0.5):
        nl = build(x, box, cutoff, cell_size=cs)
        check_against_brute_force(nl, x, box, cutoff)


def test_one_cell_non_periodic():
    rng = np.random.default_rng(13)
    box = Box.make([0.0, 0.0], [0.3, 0.25], [False, False])
    x = rng.uniform(0.0, 1.0, (200, 2)) * box.length
    nl = build(x, box, 0.5)        # cutoff larger than the box: all pairs
    check_against_brute_force(nl, x, box, 0.5)
    assert nl.nnz == 200 * 199


def test_empty_and_single():
    box = Box.make([0.0, 0.0], [1.0, 1.0], [True, False])
    nl = build(np.zeros((0, 2)), box, 0.1)
    assert nl.offsets.tolist() == [0] and nl.nnz == 0
    nl = build(np.array([[0.5, 0.5]]), box, 0.1)
    assert nl.offsets.tolist() == [0, 0] and nl.nnz == 0


@pytest.mark.parametrize("L_over_cutoff", [1.999, 1.5, 0.5])
def test_short_periodic_axis_raises(L_over_cutoff):
    cutoff = 0.2
    box = Box.make([0.0, 0.0], [1.0, L_over_cutoff * cutoff], [False, True])
    x = np.array([[0.1, 0.1], [0.2, 0.05]])
    with pytest.raises(ParameterError, match="periodic axis 1"):
        build(x, box, cutoff)
    # a non-periodic short axis is fine
    ok = build(x, Box.make([0.0, 0.0], [1.0, L_over_cutoff * cutoff], [False, False]), cutoff)
    assert ok.nnz == 2
    # the Verlet list checks radius + skin
    vl = VerletList(Box.make([0.0, 0.0], [1.0, 0.41], [False, True]), 0.2, 0.01)
    with pytest.raises(ParameterError):
        vl.update(x)


def test_bad_arguments_raise():
    box = Box.make([0.0, 0.0], [1.0, 1.0], [True, True])
    x = np.zeros((3, 2))
    with pytest.raises(ParameterError, match="cutoff"):
        build(x, box, 0.0)
    with pytest.raises(ParameterError, match="cell_size"):
        build(x, box, 0.1, cell_size=0.05)
    with pytest.raises(ParameterError, match="x.shape"):
        build(np.zeros((3, 3)), box, 0.1)


def _perturbed_lattice(rng, box, dx, jitter):
    axes = [box.lo[a] + (np.arange(int(round(box.length[a] / dx))) + 0.5) * dx for a in range(box.dim)]
    x = np.array(list(itertools.product(*axes)))
    return x + rng.uniform(-jitter, jitter, x.shape) * dx


def _wrap(x, box):
    x = x.copy()
    for a in range(box.dim):
        if box.periodic[a]:
            x[:, a] = box.lo[a] + np.mod(x[:, a] - box.lo[a], box.length[a])
    return x


@pytest.mark.parametrize("periodic", [(True, True), (False, True), (False, False)])
def test_verlet_refresh_and_rebuild(periodic):
    rng = np.random.default_rng(21)
    box = Box.make([0.0, 0.0], [1.0, 0.8], periodic)
    dx = 0.04
    radius, skin = 2.6 * dx, 0.4 * dx
    x = _perturbed_lattice(rng, box, dx, 0.2)
    vl = VerletList(box, radius, skin)
    nl = vl.update(x)
    assert vl.n_builds == 1 and nl.cutoff == pytest.approx(radius + skin)
    check_against_brute_force(nl, x, box, radius + skin)
    ind0 = nl.indices.copy()
    # small moves (< skin / 2 each, many in the same direction), some across periodic faces
    for _ in range(4):
        x = _wrap(x + rng.uniform(-1.0, 1.0, x.shape) * 0.1 * skin / np.sqrt(2), box)
        nl = vl.update(x)
    assert vl.n_builds == 1, "small moves must refresh, not rebuild"
    assert np.array_equal(nl.indices, ind0)
    # the refreshed list holds every pair within radius, with rij, dist of the new positions
    check_against_brute_force(nl, x, box, radius, exact_set=False)
    # a large move of one particle triggers a rebuild
    x = x.copy()
    x[17] += 0.6 * skin
    x = _wrap(x, box)
    nl = vl.update(x)
    assert vl.n_builds == 2
    check_against_brute_force(nl, x, box, radius + skin)
    # large moves of all particles: rebuilt, exact again
    x = _wrap(x + rng.uniform(-1.0, 1.0, x.shape) * 3 * skin, box)
    nl = vl.update(x)
    assert vl.n_builds == 3
    check_against_brute_force(nl, x, box, radius + skin)


def test_verlet_drift_accumulates_to_rebuild():
    """Displacements are measured from the last build, not the last call."""
    box = Box.make([0.0, 0.0], [1.0, 1.0], [True, True])
    rng = np.random.default_rng(3)
    x = _perturbed_lattice(rng, box, 0.05, 0.1)
    skin = 0.02
    vl = VerletList(box, 0.1, skin)
    vl.update(x)
    step = np.array([0.3 * skin, 0.0])     # 0.3, 0.6 skin: the second exceeds skin / 2
    vl.update(_wrap(x + step, box))
    assert vl.n_builds == 1
    vl.update(_wrap(x + 2 * step, box))
    assert vl.n_builds == 2


def test_verlet_zero_skin_rebuilds_every_call():
    box = Box.make([0.0, 0.0], [1.0, 1.0], [True, False])
    x = _perturbed_lattice(np.random.default_rng(4), box, 0.1, 0.2)
    vl = VerletList(box, 0.15, 0.0)
    for _ in range(3):
        nl = vl.update(x)
    assert vl.n_builds == 3
    check_against_brute_force(nl, x, box, 0.15)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("dim", [2, 3])
def test_thread_count_independent(dim):
    rng = np.random.default_rng(31)
    box = Box.make(np.zeros(dim), np.ones(dim), [True] * (dim - 1) + [False])
    x = rng.uniform(0.0, 1.0, (3000 if dim == 2 else 2000, dim))
    cutoff = 0.05 if dim == 2 else 0.12
    old = numba.get_num_threads()
    try:
        out = []
        for t in (1, 2):
            numba.set_num_threads(t)
            nl = build(x, box, cutoff)
            vl = VerletList(box, cutoff, 0.2 * cutoff)
            vl.update(x)
            r = vl.update(_wrap(x + 0.01 * cutoff, box))
            out.append((nl, r.rij.copy(), r.dist.copy()))
    finally:
        numba.set_num_threads(old)
    (a, ra, da), (b, rb, db) = out
    assert a.nnz > 10 * len(x)
    for f in ("offsets", "indices", "rij", "dist"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert np.array_equal(ra, rb) and np.array_equal(da, db)


def test_unwrapped_periodic_images_are_found():
    """Positions outside [lo, hi) on a periodic axis are any image of the same point."""
    from consph.sph.neighbours import Box, build
    x = np.array([[-0.5, 0.5], [0.55, 0.5], [2.3, 0.5]])
    nl = build(x, Box.make([0.0, 0.0], [1.0, 1.0], [True, True]), 0.1)
    pairs = set(zip(np.repeat(np.arange(3), np.diff(nl.offsets)).tolist(), nl.indices.tolist()))
    assert pairs == {(0, 1), (1, 0)} and np.allclose(nl.dist, 0.05)


@pytest.mark.parametrize("dim,periodic,partial", [(2, (True, False), None), (2, (False, False), 0.7),
                                                  (3, (True, False, True), 0.6)])
def test_one_pass_rebuild_gives_the_two_pass_lists(dim, periodic, partial, monkeypatch):
    """A build given each row's count at an earlier build (``hint``, the Verlet rebuild's one pass into a
    capacity per row) lists exactly what the two-pass build lists, in the same order: for the exact counts
    and those of nearby positions (the one pass taken: its compaction runs), of a re-sorted row order
    (VerletList.permute), and for a hint too small for some rows (the counted build again); the brute force
    agrees."""
    import consph.sph.neighbours as nbm
    compactions = []
    compact = nbm._compact
    monkeypatch.setattr(nbm, "_compact", lambda *a: (compactions.append(1), compact(*a)))
    rng = np.random.default_rng(5)
    box = Box.make([0.0] * dim, [1.0] * dim, periodic)
    dx = 0.05 if dim == 2 else 0.1
    radius, skin = 2.6 * dx, 0.3 * dx
    x = _perturbed_lattice(rng, box, dx, 0.3)
    pf = None if partial is None else int(partial * len(x))
    vl = VerletList(box, radius, skin, partial_from=pf)
    vl.update(x)
    x2 = x + rng.uniform(-1.0, 1.0, x.shape) * 0.2 * skin
    x2[7] += 0.6 * skin
    x2 = _wrap(x2, box)                                # a rebuild (one particle past skin / 2), from the first counts
    ref = build(x2, box, radius + skin, partial_from=pf)
    nl = vl.update(x2)
    assert vl.n_builds == 2 and len(compactions) == 1
    assert np.array_equal(nl.offsets, ref.offsets) and np.array_equal(nl.indices, ref.indices)
    if pf is None:
        check_against_brute_force(nl, x2, box, radius + skin)
    exact = build(x2, box, radius + skin, partial_from=pf, hint=np.diff(ref.offsets))
    assert len(compactions) == 2
    assert np.array_equal(exact.offsets, ref.offsets) and np.array_equal(exact.indices, ref.indices)
    small = build(x2, box, radius + skin, partial_from=pf, hint=np.diff(ref.offsets) // 4)
    assert len(compactions) == 2                                   # overflowed: counted, then filled
    assert np.array_equal(small.offsets, ref.offsets) and np.array_equal(small.indices, ref.indices)
    # rows re-sorted before the next rebuild: the capacities follow their rows
    perm = rng.permutation(len(x)) if pf is None else np.concatenate([rng.permutation(pf), pf + rng.permutation(len(x) - pf)])
    x3 = _wrap(x2[perm] + rng.uniform(-1.0, 1.0, x.shape) * 0.2 * skin, box)
    vl.permute(perm)
    assert np.array_equal(vl._hint, np.diff(ref.offsets)[perm])
    nl3 = vl.update(x3, due=True)
    assert len(compactions) == 3
    ref3 = build(x3, box, radius + skin, partial_from=pf)
    assert np.array_equal(nl3.offsets, ref3.offsets) and np.array_equal(nl3.indices, ref3.indices)
