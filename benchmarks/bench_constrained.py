"""Cost of one constrained-SPH step in a 2D periodic box, split into its stages.

For N = 1e3, 1e4, 1e5 fluid particles (square lattices, side n = round(sqrt N)) in
a unit periodic box with a smooth compressive + rotational velocity field
(v = U (Taylor-Green) + U/10 grad(cos 2 pi x cos 2 pi y) / 2 pi), prints per step:

- RATES: one fluid_rates call (constraint force, viscosity)
- Jacobian: assembly of the sparse J (csr) -- the solver itself is matrix-free, this
  is the cost an explicit method (or the OSQP path) would pay per Gauss-Newton iteration
- solve: the whole stage 4 (Gauss-Newton + CG + RATTLE velocity projection)
- CG iterations per step with warm start (previous increment) and cold (zero)

and the growth exponent of the solve time with N (least squares on log-log).

Usage:  python benchmarks/bench_constrained.py [--sizes 1000 10000 100000] [--steps 3]
"""
import argparse
import time

import numba
import numpy as np

from consph import scene as sc
from consph.constrained import Constrained, ConstrainedParams
from consph.constraints import jacobian


def make_scene(n):
    dx = 1.0 / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0.0, 0.0], [1.0, 1.0])
    return b.build(box=([0.0, 0.0], [1.0, 1.0]), periodic=(True, True), terms=[sc.Viscosity(1e-2)],
                   h_factor=1.3, kernel="cubic_spline", u_ref=1.0)


def init_velocity(sim):
    k = 2 * np.pi
    x, y = sim.x[:, 0], sim.x[:, 1]
    sim.v[:, 0] = np.sin(k * x) * np.cos(k * y) - 0.1 * np.sin(k * x) * np.cos(k * y)
    sim.v[:, 1] = -np.cos(k * x) * np.sin(k * y) - 0.1 * np.cos(k * x) * np.sin(k * y)


def run(n, steps, warm):
    s = make_scene(n)
    sim = Constrained(s, ConstrainedParams(tol=1e-4, warm_start=warm))
    init_velocity(sim)
    sim.step(sim.stable_dt())                          # compile and settle
    t_rates = t_jac = t_solve = 0.0
    cg = gn = 0
    f = np.empty_like(sim.f)
    for _ in range(steps):
        t0 = time.perf_counter()
        sim.rates(f)
        t_rates += time.perf_counter() - t0
        nl = sim.neighbours.nl
        t0 = time.perf_counter()
        jacobian(sim.nf, s.kernel, s.h, nl, sim.m, sim.rho0, s.dim)
        t_jac += time.perf_counter() - t0
        sim.step(sim.stable_dt())
        t_solve += sim.last["solve_s"]
        cg += sim.last["cg_iters"] + sim.last["vel_iters"]
        gn += sim.last["gn_iters"]
    return dict(N=sim.nf, rates=t_rates / steps, jac=t_jac / steps, solve=t_solve / steps,
                cg=cg / steps, gn=gn / steps)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--steps", type=int, default=3)
    a = ap.parse_args()
    print(f"threads = {numba.get_num_threads()}, tol = 1e-4, {a.steps} timed steps per size")
    print(f"{'N':>8} {'RATES s':>10} {'J asm s':>10} {'solve s':>10} {'GN/step':>8} {'CG warm':>8} {'CG cold':>8}")
    rows = []
    for N in a.sizes:
        n = int(round(np.sqrt(N)))
        w = run(n, a.steps, True)
        c = run(n, a.steps, False)
        rows.append(w)
        print(f"{w['N']:>8d} {w['rates']:>10.4f} {w['jac']:>10.4f} {w['solve']:>10.4f} {w['gn']:>8.1f} "
              f"{w['cg']:>8.1f} {c['cg']:>8.1f}", flush=True)
    if len(rows) > 1:
        N = np.log([r["N"] for r in rows])
        T = np.log([r["solve"] for r in rows])
        print(f"solve time ~ N^{np.polyfit(N, T, 1)[0]:.2f}")


if __name__ == "__main__":
    main()
