"""Throughput of the WCSPH step on a 2D periodic box of fluid, for sizes and thread counts.

Scene: a square lattice filling the periodic unit square, cubic spline, h = 1.3 dx,
Tait pressure and Monaghan-Cleary viscosity on, c0 = 10 m/s, a small seeded random
velocity (plus an optional uniform drift) so that particles move and the Verlet list
is refreshed and, from time to time, rebuilt.  The time step is the stable dt of the
initial state, the same for every thread count.

For every (N, threads) the script

1. builds the scene and the integrator and takes ``--warmup`` steps (numba compilation
   and first-touch excluded from the timings),
2. times ``sim.step(dt)`` over ``--steps`` K steps, ``--repeats`` times, and reports the
   median as microseconds per particle-step and million particle-steps per second,
3. at the final state, times one neighbour build (``consph.sph.neighbours.build`` with the
   Verlet cutoff radius + skin), one refresh (rij, dist), and one RATES
   (``sim.rates(sim._f_new, sim._drho_new)``: Verlet update, which is a refresh here,
   EOS and the fluid-rates loop), medians of ``--repeats``,
4. compares the final state (x, v, rho after the same steps) across thread counts: it
   must be bit-identical (every parallel loop writes only its own rows).

Usage::

    python benchmarks/bench_wcsph.py --sizes 1e4,1e5 --threads 1,2 --steps 10
    python benchmarks/bench_wcsph.py --sizes 1e6 --threads 2 --steps 5   # ~1 GB, minutes

numba's thread pool has NUMBA_NUM_THREADS threads (default: the number of cores);
thread counts above it are skipped.
"""
import argparse
import math
import statistics
import sys
import time

import numpy as np


def parse_list(s, conv):
    return [conv(float(v)) for v in s.split(",") if v.strip()]


def make_sim(n_target, c0, nu, vel, drift, seed):
    from consph.sph.scene import SceneBuilder, Viscosity
    from consph.schemes.wcsph import WCSPH, WCSPHParams
    n_side = max(8, int(round(math.sqrt(n_target))))
    L = 1.0
    dx = L / n_side
    b = SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0.0, 0.0], [L, L])
    s = b.build(box=([0.0, 0.0], [L, L]), periodic=(True, True), terms=[Viscosity(nu)],
                h_factor=1.3, kernel="cubic_spline", u_ref=1.0)
    sim = WCSPH(s, WCSPHParams(c0=c0))
    rng = np.random.default_rng(seed)
    sim.v[:] = np.asarray(drift, dtype=float) + vel * rng.uniform(-1.0, 1.0, sim.v.shape)
    sim.rates(sim.f, sim.drho)          # f^n, drho^n consistent with the new velocity
    return sim


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def bench_one(n_target, threads, args, dt):
    import numba
    from consph.sph import neighbours
    numba.set_num_threads(threads)
    sim = make_sim(n_target, args.c0, args.nu, args.vel, args.drift, args.seed)
    n = sim.nf
    for _ in range(args.warmup):
        sim.step(dt)
    builds0 = sim.neighbours.n_builds

    def k_steps():
        for _ in range(args.steps):
            sim.step(dt)
    t_step = median_time(k_steps, args.repeats)
    n_steps_timed = args.steps * args.repeats
    rebuilds = sim.neighbours.n_builds - builds0
    state = (sim.x.copy(), sim.v.copy(), sim.rho.copy())
    rho_err = float(np.abs(sim.rho / sim.scene.rho0 - 1.0).max())

    vl, box = sim.neighbours, sim.scene.box
    cutoff = vl.radius + vl.skin
    x = sim.x.copy()
    t_build = median_time(lambda: neighbours.build(x, box, cutoff), args.repeats)
    nl = neighbours.build(x, box, cutoff)
    t_refresh = median_time(lambda: neighbours.refresh(nl, x, box), args.repeats)
    t_rates = median_time(lambda: sim.rates(sim._f_new, sim._drho_new), args.repeats)
    return dict(N=n, threads=threads, us_per_ps=1e6 * t_step / (args.steps * n),
                mps=args.steps * n / t_step / 1e6, step_ms=1e3 * t_step / args.steps,
                build_ms=1e3 * t_build, refresh_ms=1e3 * t_refresh, rates_ms=1e3 * t_rates,
                rebuilds=rebuilds, steps=n_steps_timed, nnz_per=nl.nnz / n, rho_err=rho_err,
                state=state)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1e4,1e5", help="particle counts, comma separated (1e6: heavy)")
    ap.add_argument("--threads", default="1,2", help="numba thread counts, comma separated")
    ap.add_argument("--steps", type=int, default=10, help="K steps per timed repeat")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats (median reported)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps first")
    ap.add_argument("--c0", type=float, default=10.0, help="sound speed (m/s)")
    ap.add_argument("--nu", type=float, default=1e-6, help="kinematic viscosity (m^2/s)")
    ap.add_argument("--vel", type=float, default=0.1, help="random velocity amplitude (m/s)")
    ap.add_argument("--drift", default="0.5,0.25", help="uniform drift velocity (m/s), 'vx,vy'")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    args.drift = [float(v) for v in args.drift.split(",")]
    sizes = parse_list(args.sizes, int)
    import numba
    pool = numba.config.NUMBA_NUM_THREADS
    threads = []
    for t in parse_list(args.threads, int):
        if 1 <= t <= pool:
            threads.append(t)
        else:
            print(f"# skipping threads={t}: numba pool has NUMBA_NUM_THREADS={pool}", file=sys.stderr)
    if not threads:
        ap.error("no usable thread count")

    print(f"# WCSPH 2D periodic box, cubic spline, h = 1.3 dx, c0 = {args.c0}, nu = {args.nu}, "
          f"v = drift {args.drift} + U(-{args.vel}, {args.vel})")
    print(f"# {args.warmup} warm-up steps, then median of {args.repeats} x {args.steps} steps; "
          f"component times: median of {args.repeats}; numba pool {pool} threads")
    head = (f"{'N':>9} {'thr':>3} {'us/(p*step)':>11} {'Mp-steps/s':>10} {'step ms':>9} "
            f"{'build ms':>9} {'refresh ms':>10} {'RATES ms':>9} {'rebuilds':>9} {'nbrs/p':>6} {'max drho':>9}")
    rows, identical = [], {}
    for n in sizes:
        numba.set_num_threads(threads[-1])
        dt = make_sim(n, args.c0, args.nu, args.vel, args.drift, args.seed).stable_dt()
        print(f"# N~{n}: dt = {dt:.4g} s")
        results = []
        for t in threads:
            r = bench_one(n, t, args, dt)
            results.append(r)
            rows.append(r)
        ref = results[0]["state"]
        identical[results[0]["N"]] = [
            (r["threads"], all(np.array_equal(a, b) for a, b in zip(ref, r["state"]))) for r in results[1:]]
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['N']:>9} {r['threads']:>3} {r['us_per_ps']:>11.3f} {r['mps']:>10.3f} {r['step_ms']:>9.2f} "
              f"{r['build_ms']:>9.2f} {r['refresh_ms']:>10.2f} {r['rates_ms']:>9.2f} "
              f"{r['rebuilds']:>4}/{r['steps']:<4} {r['nnz_per']:>6.1f} {r['rho_err']:>9.2e}")
    print("# rebuilds: Verlet rebuilds during the timed steps / timed steps; nbrs/p: list entries per "
          "particle (radius + skin); max drho: max |rho/rho0 - 1| at the end")
    print("# RATES = sim.rates(): Verlet update (a refresh here) + EOS + fluid-rates loop")
    ok = True
    for n, cmp in identical.items():
        for t, same in cmp:
            ok &= same
            print(f"# N={n}: final state threads={threads[0]} vs threads={t}: "
                  f"{'bit-identical' if same else 'DIFFERENT'}")
    numba.set_num_threads(pool)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
