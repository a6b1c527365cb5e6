"""Cell-ordered rows (issue 14, item 2): a re-sort at neighbour rebuilds is invisible in the outputs.

The rows of a scheme are re-sorted by cell at rebuilds (``--set order=cell``), fluid and walls
each in their own block, carrying permanent ids; outputs come back in the scene's order.  A
re-sort changes the order of every neighbour sum, so runs agree to rounding, not bit for bit;
a restart across re-sorts is bit for bit (tests/infra/test_restart.py, the ``-sorted`` runs).
"""
import dataclasses
import os

import numpy as np
import pytest

from consph.cases import get_case
from consph.errors import ParameterError
from consph.run.simulate import run_case
from consph.schemes import get_scheme
from consph.sph.neighbours import Box, cell_order, morton_order


def test_cell_order_is_a_blockwise_sort():
    rng = np.random.default_rng(3)
    x = rng.random((500, 2))
    box = Box.make([0.0, 0.0], [1.0, 1.0], [False, False])
    perm = cell_order(x, box, 0.1, n0=300)
    assert np.array_equal(np.sort(perm[:300]), np.arange(300))            # fluid stays fluid ...
    assert np.array_equal(np.sort(perm[300:]), np.arange(300, 500))       # ... walls stay walls
    cell = np.floor(x[perm] / 0.1).astype(int)
    key = cell[:, 0] * 10 + cell[:, 1]
    assert np.all(np.diff(key[:300]) >= 0) and np.all(np.diff(key[300:]) >= 0)
    same = key[:300][1:] == key[:300][:-1]                                # stable within a cell
    assert np.all(np.diff(perm[:300])[same] > 0)


def test_morton_order_is_a_blockwise_z_order():
    """Each block sorted along the Z curve: the interleaved bits of the cell coordinates never decrease, and
    two rows of one cell keep their order; on a 4 x 4 lattice of cells the curve visits them in Z order."""
    rng = np.random.default_rng(5)
    x = rng.random((600, 3))
    box = Box.make([0.0] * 3, [1.0] * 3, [False] * 3)
    perm = morton_order(x, box, 0.4, n0=400)                 # cells of 0.1
    assert np.array_equal(np.sort(perm[:400]), np.arange(400)) and np.array_equal(np.sort(perm[400:]), np.arange(400, 600))
    k = np.floor(x[perm] / 0.1).astype(np.int64)
    key = sum(((k[:, a] >> b) & 1) << (3 * b + a) for a in range(3) for b in range(4))
    assert np.all(np.diff(key[:400]) >= 0) and np.all(np.diff(key[400:]) >= 0)
    same = key[:400][1:] == key[:400][:-1]
    assert np.all(np.diff(perm[:400])[same] > 0)
    g = (np.stack(np.meshgrid(np.arange(4), np.arange(4), indexing="ij"), -1).reshape(-1, 2) + 0.5) * 0.25
    order = morton_order(g, Box.make([0.0, 0.0], [1.0, 1.0], [False, False]), 1.0)
    assert [tuple((g[i] * 4).astype(int)) for i in order[:8]] == [(0, 0), (1, 0), (0, 1), (1, 1),
                                                                  (2, 0), (3, 0), (2, 1), (3, 1)]


def test_unknown_order_is_refused():
    with pytest.raises(ParameterError, match="order"):
        get_case("dam-break").Params.from_overrides({"order": "hilbert"})


def _shuffled(scene, seed):
    """The scene with its fluid rows and its wall rows each in a random order, and that permutation."""
    pa, nf = scene.particles, scene.particles.n_fluid
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.permutation(nf), nf + rng.permutation(pa.n - nf)])
    parts = dataclasses.replace(pa, **{k: getattr(pa, k)[q].copy() for k in ("x", "v", "rho", "p", "m", "kind")})
    return dataclasses.replace(scene, particles=parts), q


# per scheme: the forced dt, extra settings, and the agreement required of x (in dx), v (of max |v|), p (of max |p|).
# The constrained solves stop at a tolerance, and a different summation order stops them at a different
# iterate: at tol = 1e-3 the runs differ by 2e-2 dx, at 1e-5 by 7e-4 dx (measured), so the comparison runs at
# tol = 1e-8 (measured: WCSPH 1e-14, 5e-15, 3e-14; constrained 1.7e-7, 2.7e-7, 9.6e-6; at 1e-7 1.65e-6, 4.5e-6,
# 1.0e-4 since the rest density of a full support, 4432f91: this N = 8 column starts at rest, no longer 1 %
# compressed, and its run differs; before it, 1.2e-7, 2.4e-7, 1.2e-5 at 1e-7).
ORDER_RUNS = {"wcsph": (5e-4, {}, 1e-11, 1e-11, 1e-11),
              "constrained": (2e-3, {"tol": 1e-8, "max_iter": 50, "qp_solver": "mprgp"}, 1e-6, 2e-6, 1e-4)}


@pytest.mark.parametrize("scheme,order", [(s, "cell") for s in ORDER_RUNS] + [("wcsph", "morton")])
def test_a_permuted_input_gives_outputs_in_its_own_order(scheme, order):
    """Dam break N = 8 to t = 0.12 s at a forced dt: the scene in creation order without re-sorts, and the
    same scene with shuffled rows re-sorted by cell at every rebuild; the second's outputs, in its own
    (shuffled) order, equal the first's to rounding (the constrained scheme's: to its solver tolerance)."""
    dt, extra, tx, tv, tp = ORDER_RUNS[scheme]
    c = get_case("dam-break")
    base = dict(extra, dt=dt)
    ref_p, sorted_p = c.Params.from_overrides(base), c.Params.from_overrides(dict(base, order=order))
    scene = c.scene(ref_p, 8)
    shuffled, q = _shuffled(scene, 7)
    ref = get_scheme(scheme).from_case(scene, ref_p)
    sim = get_scheme(scheme).from_case(shuffled, sorted_p)
    for _ in range(int(round(0.12 / dt))):
        ref.step(dt)
        sim.step(dt)
    assert sim.neighbours.n_builds >= 2 and not np.array_equal(sim.ids, np.arange(sim.ids.size))   # re-sorted
    assert np.array_equal(sim.original_order(sim.kind), scene.particles.kind[q])
    assert np.array_equal(sim.original_order(sim.m), scene.particles.m[q])
    ex = np.abs(sim.original_order(sim.x) - ref.x[q]).max() / scene.dx
    ev = np.abs(sim.original_order(sim.v) - ref.v[q]).max() / np.abs(ref.v).max()
    pref = ref.pressure()[q].copy()
    ep = np.abs(sim.original_order(sim.pressure()) - pref).max() / np.abs(pref).max()
    assert ex <= tx and ev <= tv and ep <= tp, (ex, ev, ep)


def test_final_state_is_written_in_the_scene_order(tmp_path):
    """final.npz of a re-sorted run lists the particles as the scene built them (kind, m exactly; x to rounding)."""
    out = {}
    for order in ("scene", "cell"):
        d = str(tmp_path / order)
        run_case(case="dam-break", scheme="wcsph", resolution=8, t_end=0.02, out=d,
                 overrides={"order": order, "dt": 2e-4})
        with np.load(os.path.join(d, "final.npz")) as z:
            out[order] = {k: z[k] for k in z.files}
    a, b = out["scene"], out["cell"]
    assert np.array_equal(a["kind"], b["kind"]) and np.array_equal(a["m"], b["m"])
    assert np.allclose(a["x"], b["x"], rtol=0.0, atol=1e-9)
