"""Cost of one constrained-SPH step, split into its stages, against a WCSPH step of the same scene.

Two 2D scenes (cubic spline, h = 1.3 dx), N = 1e3, 1e4, 1e5 fluid particles:

- ``box``: a unit periodic box (equality constraints, CG), a lattice jittered by 0.05 dx
  (seeded) in a Taylor-Green vortex of 0.9 U, U = 1 m/s, viscosity nu = 1e-4 (the flow CFL, not the viscous limit, sets dt): the
  disorder makes density errors every step (on a perfect lattice a divergence-free flow
  needs no solve at all: 0 iterations);
- ``column``: a square water column of height H = 1 m in an Adami tank (3 wall layers),
  free surface, hydrostatic initial pressure (unilateral constraints on fluid and wall
  rows, MPRGP): the pressure field is global, the hard case for the iterations.

For every scene and N, interleaved on the same state of the machine: ``--warmup``
steps (default 40: numba compilation, and the flow's own development - on the first
steps the box is still a lattice and needs almost no iterations, which understates the
cost of a developed flow several-fold) then ``--steps`` timed steps of the constrained
scheme, recording per step

- step: the whole ``sim.step(dt)`` (wall time, ms)
- RATES: one ``fluid_rates`` call with the constraint force (timed separately, ms)
- J asm: assembling the sparse Jacobian J (csr) once - the solver is matrix-free, this is
  what an explicit method (or the OSQP path) would pay per Gauss-Newton iteration (ms)
- solve: stage 4 (Gauss-Newton position projection + velocity projection, ms)
- GN, pos its, vel its: Gauss-Newton iterations, inner CG / MPRGP products of the
  position solves and of the velocity solve, per step

and the WCSPH step of the same scene (c0 = 10 U, the cases' default): the mean of
``--wsteps`` steps after ``--wwarmup``, neighbour rebuilds amortised, so that
"constrained / WCSPH" compares two figures taken side by side.  Finally the growth
exponents of solve time and iterations with N (least squares on log-log).
``--precond`` and ``--proximal`` take comma lists (every pair is run): ``jacobi`` against
``auto`` (the default, consph.schemes.constrained.preconditioners) and ``schwarz``;
``--proximal 0,1e-4,1e-3`` the velocity solve's proximal term (consph.schemes.constrained.projection).  ``--tol`` and
``--proximal`` default to ConstrainedParams' defaults (1e-3, 3e-4).

Usage::

    python benchmarks/bench_constrained.py [--sizes 1e3,1e4,1e5] [--scenes box,column] [--steps 10]
        [--warmup 40] [--tol 1e-3] [--precond auto] [--proximal 3e-4] [--formulation projection]
"""
import argparse
import os
import statistics
import sys
import time

import numba
import numpy as np

from consph.sph import scene as sc
from consph.schemes.constrained.base import Constrained
from consph.schemes.constrained.params import ConstrainedParams
from consph.schemes.constrained.constraints import jacobian
from consph.sph.particles import lattice
from consph.schemes.wcsph import WCSPH, WCSPHParams

# the column is the solver scene of tests/schemes/test_constrained.py, kept with the tests' scenes (not a case)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from scenes import still_column  # noqa: E402

DEFAULTS = ConstrainedParams()


def box_scene(N, jitter=0.05):
    n = int(round(np.sqrt(N)))
    dx = 1.0 / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    x = lattice([0.0, 0.0], [1.0, 1.0], dx) + jitter * dx * np.random.default_rng(1).standard_normal((n * n, 2))
    b.add_particles(np.mod(x, 1.0))
    return b.build(box=([0.0, 0.0], [1.0, 1.0]), periodic=(True, True), terms=[sc.Viscosity(1e-4)],
                   h_factor=1.3, kernel="cubic_spline", u_ref=1.0)


def column_scene(N, H=1.0):
    return still_column(int(round(np.sqrt(N))), H)


def init_box_velocity(sim):
    k = 2 * np.pi
    x, y = sim.x[:, 0], sim.x[:, 1]
    sim.v[:, 0] = 0.9 * np.sin(k * x) * np.cos(k * y)
    sim.v[:, 1] = -0.9 * np.cos(k * x) * np.sin(k * y)


SCENES = {"box": (box_scene, init_box_velocity), "column": (column_scene, None)}


def constrained_run(scene_name, N, a, precond, proximal):
    make, init = SCENES[scene_name]
    s = make(N)
    sim = Constrained.build(s, ConstrainedParams(tol=a.tol, precond=precond, proximal=proximal, formulation=a.formulation))
    if init:
        init(sim)
        sim.rates(sim.f)
    for _ in range(a.warmup):
        sim.step(sim.stable_dt())
    rec = dict(step=[], rates=[], jac=[], solve=[], gn=[], pos=[], vel=[])
    f = np.empty_like(sim.f)
    for _ in range(a.steps):
        t0 = time.perf_counter()
        sim.rates(f)
        rec["rates"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        jacobian(sim.nf, s.kernel, s.h, sim.neighbours.nl, sim.m, sim.rho0, s.dim, sim.nc)
        rec["jac"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sim.step(sim.stable_dt())
        rec["step"].append(time.perf_counter() - t0)
        L = sim.last
        assert a.formulation != "projection" or L["residual_after"] <= a.tol
        rec["solve"].append(L["solve_s"])
        rec["gn"].append(L["gn_iters"])
        rec["pos"].append(L["cg_iters"])
        rec["vel"].append(L["vel_iters"])
    out = {k: float(np.mean(v)) for k, v in rec.items()}
    out.update(N=sim.nf, nc=sim.nc, dt=sim.last["dt"])
    return out


def wcsph_step(scene_name, N, a):
    make, init = SCENES[scene_name]
    s = make(N)
    sim = WCSPH(s, WCSPHParams(c0=10.0 * s.u_ref))
    if init:
        init(sim)
    for _ in range(a.wwarmup):
        sim.step(sim.stable_dt())
    ts = []
    for _ in range(a.wsteps):
        dt = sim.stable_dt()
        t0 = time.perf_counter()
        sim.step(dt)
        ts.append(time.perf_counter() - t0)
    return statistics.mean(ts), dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1e3,1e4,1e5")
    ap.add_argument("--scenes", default="box,column")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=40)
    ap.add_argument("--wwarmup", type=int, default=5, help="WCSPH warm-up steps (its cost per step does not "
                    "depend on the flow's state; the jittered box fails WCSPH's density bound after ~80 steps)")
    ap.add_argument("--wsteps", type=int, default=40, help="timed WCSPH steps (mean: neighbour rebuilds amortised)")
    ap.add_argument("--proximal", default=repr(DEFAULTS.proximal), help="comma list of ConstrainedParams.proximal values")
    ap.add_argument("--tol", type=float, default=DEFAULTS.tol)
    ap.add_argument("--precond", default="auto")
    ap.add_argument("--formulation", default=DEFAULTS.formulation, help="the constrained formulation (FORMULATIONS)")
    a = ap.parse_args(argv)
    sizes = [int(float(v)) for v in a.sizes.split(",")]
    print(f"threads = {numba.get_num_threads()}, tol = {a.tol:g}, {a.warmup} warm-up + {a.steps} timed steps "
          f"(WCSPH: {a.wsteps}); times in ms per step (means)")
    hdr = (f"{'scene':>6} {'prec':>6} {'prox':>6} {'N':>7} {'step':>8} {'RATES':>7} {'J asm':>7} {'solve':>8} {'GN':>4} "
           f"{'pos its':>7} {'vel its':>7} {'WCSPH':>7} {'ratio':>6} {'dt ratio':>8}")
    print(hdr)
    for scene_name in a.scenes.split(","):
        for precond, prox in [(pc, float(px)) for pc in a.precond.split(",") for px in a.proximal.split(",")]:
            rows = []
            for N in sizes:
                c = constrained_run(scene_name, N, a, precond, prox)
                w, wdt = wcsph_step(scene_name, N, a)
                rows.append(c)
                print(f"{scene_name:>6} {precond:>6} {prox:>6.0e} {c['N']:>7d} {1e3 * c['step']:>8.1f} {1e3 * c['rates']:>7.1f} "
                      f"{1e3 * c['jac']:>7.1f} {1e3 * c['solve']:>8.1f} {c['gn']:>4.1f} {c['pos']:>7.1f} "
                      f"{c['vel']:>7.1f} {1e3 * w:>7.2f} {c['step'] / w:>6.1f} {c['dt'] / wdt:>8.1f}", flush=True)
            if len(rows) > 1:
                lN = np.log([r["N"] for r in rows])
                e_t = np.polyfit(lN, np.log([r["solve"] for r in rows]), 1)[0]
                its = [max(r["pos"] + r["vel"], 1.0) for r in rows]
                e_i = np.polyfit(lN, np.log(its), 1)[0]
                print(f"{scene_name:>6} {precond:>6} {prox:>6.0e}: solve time ~ N^{e_t:.2f}, iterations ~ N^{e_i:.2f}")


if __name__ == "__main__":
    main()
