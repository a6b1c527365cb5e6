"""The pair-loop micro-benchmark: RATES and the Antuono density gradient alone, ns per stored neighbour pair.

A square patch of 2D water (``--n`` x ``--n`` particles, default 95 x 95 = 9,025) on a lattice jittered by
``--jitter`` dx (uniform, seed 0), cubic spline, h = 1.3 dx, a Verlet skin of ``--skin`` of the support (0.2, the issue's setting, in both trees), no
walls, the dam break's terms (gravity, Monaghan-Cleary viscosity nu = 1e-6 m^2/s, artificial viscosity
alpha = 0.02, Antuono delta-SPH delta = 0.1, c0 = 10 m/s), density 1 % perturbed and small random
velocities, so every term of the fluid-fluid body is live.  The WCSPH scheme is built from the public
API; ``sim.rates`` is called ``--calls`` times and the two passes (looked up in consph.schemes.wcsph, as
benchmarks/bench_passes.py wraps them) timed: the minimum per pass, ns per stored pair.

With ``--base REF`` the same script runs in a git worktree of REF and in this tree, alternating
(``--rounds``), each a fresh process (warm numba caches: a first untimed call compiles).

    python benchmarks/bench_pairloop.py [--n 95] [--calls 15] [--threads 1] [--skin 0.2] [--base REF --rounds 3]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def measure(n, jitter, calls, skin):
    """{pass: min seconds}, stored pairs, fluid rows: the two passes of ``calls`` calls of ``sim.rates``."""
    import numpy as np
    from consph.schemes import get_scheme
    import consph.schemes.wcsph as W
    from consph.sph import scene as sc

    dx = 1.0 / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0.0, 0.0], [1.0, 1.0])
    pad = 4 * dx
    terms = [sc.Gravity((0.0, -9.81)), sc.Viscosity(1e-6), sc.FreeSurface(), sc.ArtificialViscosity(0.02),
             sc.DensityDiffusion(0.1, "antuono")]
    s = b.build(box=([-pad, -pad], [1.0 + pad, 1.0 + pad]), periodic=(False, False), terms=terms, h_factor=1.3,
                kernel="cubic_spline", u_ref=1.0)
    rng = np.random.default_rng(0)
    pa = s.particles
    pa.x[:] += jitter * dx * rng.uniform(-1.0, 1.0, pa.x.shape)
    pa.v[:] = 0.01 * rng.standard_normal(pa.v.shape)
    sim = get_scheme("wcsph")(s, W.WCSPHParams(c0=10.0, skin=skin))
    sim.rho[:] = 1000.0 * (1.0 + 0.01 * rng.standard_normal(sim.rho.shape))
    f, drho = np.zeros_like(sim.f), np.zeros_like(sim.drho)
    best = {}
    for name in ("fluid_rates", "density_gradient"):
        fn = getattr(W, name)

        def timed(*a, _fn=fn, _name=name, **k):
            t0 = time.perf_counter()
            out = _fn(*a, **k)
            timed.last[_name] = time.perf_counter() - t0
            return out
        timed.last = best.setdefault("_last", {})
        setattr(W, name, timed)
    sim.rates(f, drho)                               # compiles (or loads the cache)
    last = best.pop("_last")
    out = {"fluid_rates": [], "density_gradient": []}
    for _ in range(calls):
        sim.rates(f, drho)
        for k in out:
            out[k].append(last[k])
    nl = sim.neighbour_lists()
    return {k: min(v) for k, v in out.items()}, int(nl.offsets[sim.nf]), sim.nf


def worker(a):
    t, nnz, nf = measure(a.n, a.jitter, a.calls, a.skin)
    print(json.dumps({"times": t, "pairs": nnz, "rows": nf}))


def run_tree(tree, a):
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_NUM_THREADS=str(a.threads), OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--n", str(a.n), "--jitter", str(a.jitter),
           "--calls", str(a.calls), "--skin", str(a.skin)]
    p = subprocess.run(cmd, env=env, cwd=str(tree), capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"bench_pairloop failed in {tree}:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=95)
    ap.add_argument("--jitter", type=float, default=0.1)
    ap.add_argument("--calls", type=int, default=15)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--skin", type=float, default=0.2, help="Verlet skin, fraction of the support")
    ap.add_argument("--base", default=None, help="a commit to alternate with this tree (a git worktree)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        return worker(a)
    sys.path.insert(0, str(REPO / "tools"))
    import bitcompare as bc
    made, sides = [], [("head", REPO)]
    tmp = Path(tempfile.mkdtemp(prefix="pairloop-"))
    try:
        if a.base:
            bc.make_worktree(a.base, tmp / "base", made)
            sides.insert(0, ("base", tmp / "base"))
        res = {name: [] for name, _ in sides}
        for k in range(a.rounds):
            for name, tree in sides:
                r = run_tree(tree, a)
                res[name].append(r)
                ns = {p: 1e9 * t / r["pairs"] for p, t in r["times"].items()}
                print(f"{name} round {k + 1}: {r['rows']} rows, {r['pairs'] / r['rows']:.1f} stored pairs / row; "
                      f"RATES {ns['fluid_rates']:.2f} ns / pair, density gradient {ns['density_gradient']:.2f}",
                      flush=True)
        for name, _ in sides:
            med = {p: statistics.median(1e9 * r["times"][p] / r["pairs"] for r in res[name])
                   for p in ("fluid_rates", "density_gradient")}
            print(f"{name} median of {a.rounds}: RATES {med['fluid_rates']:.2f} ns / pair, density gradient "
                  f"{med['density_gradient']:.2f} ns / pair ({a.threads} thread(s))")
    finally:
        bc.remove_worktrees(made)


if __name__ == "__main__":
    main()
