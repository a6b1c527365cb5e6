"""Both schemes in one table: microseconds per particle-step, where the time goes, growth with N.

Scenes are those of ``bench_constrained.SCENES`` (2D, cubic spline, h = 1.3 dx): ``box``, a
periodic box with a rotational + compressive velocity (equality constraints), and
``column``, a water column at rest in an Adami tank with a free surface (unilateral
constraints, walls).  Both schemes run the same scene: WCSPH with c0 = 10 u_ref (the cases'
default), the constrained scheme with tol = 1e-4; each takes its own stable time step (the
constrained one is free of the sound speed, so it is larger).  After ``--warmup`` untimed
steps, ``--steps`` steps are timed one by one (the median step and its split are reported),
and each stage is timed exclusively (a stage's time excludes the stages it calls) by
wrapping, on the instance or the module, the calls below:

- neighbours: ``sim.neighbours.update`` (Verlet check, refresh or rebuild)
- RATES: ``sim.rates`` (EOS, pair terms; WCSPH also the density rate)
- assembly (constrained): ``density`` and ``j_u`` (constraint values sigma and J v) and
  ``sim.solver.operator`` (the matrix-free operator J M^-1 J^T, built per projection)
- solve (constrained): the rest of ``sim.solve`` (Gauss-Newton, CG / MPRGP iterations,
  displacement and velocity kicks)
- other: predictor, corrector and state checks (step total minus the stages)

The growth exponent k of the step time t ~ N^k is a least-squares fit on log-log over
the sizes.  Figures from a machine with other jobs running are inflated: say so.

Usage::

    python benchmarks/bench_all.py                       # N ~ 1e3, 1e4, 1e5; 5 timed steps
    python benchmarks/bench_all.py --sizes 1e3,1e4 --steps 3
"""
import argparse
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
STAGES = ("neighbours", "RATES", "assembly", "solve")


class Stopwatch:
    """Exclusive wall time per stage of wrapped callables (nested calls are subtracted)."""

    def __init__(self):
        self.total = {}
        self._stack = []
        self._undo = []

    def wrap(self, owner, attr, stage):
        if not hasattr(owner, attr):
            return False
        fn = getattr(owner, attr)

        def timed(*a, **k):
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                el = time.perf_counter() - t0
                inner = self._stack.pop()
                self.total[stage] = self.total.get(stage, 0.0) + el - inner
                if self._stack:
                    self._stack[-1] += el
        own = isinstance(owner, type(sys)) or attr in vars(owner)    # a module's, or the instance's own
        setattr(owner, attr, timed)
        self._undo.append((owner, attr, fn, own))
        return True

    def restore(self):
        for owner, attr, fn, own in reversed(self._undo):
            if own:
                setattr(owner, attr, fn)
            else:
                delattr(owner, attr)           # the wrapper shadowed a class method: drop it
        self._undo.clear()


def scenes():
    """{name: (make(N) -> scene, init(sim) or None)} from bench_constrained (box, column)."""
    import bench_constrained as bc
    if hasattr(bc, "SCENES"):
        return dict(bc.SCENES)
    return {"box": (lambda N: bc.make_scene(round(np.sqrt(N))), bc.init_velocity)}     # older interface


def make(scheme, scene_name, n_target):
    make_scene, init = scenes()[scene_name]
    s = make_scene(n_target)
    if scheme == "wcsph":
        from consph.schemes.wcsph import WCSPH, WCSPHParams
        sim = WCSPH(s, WCSPHParams(c0=10.0 * s.u_ref))        # the cases' default c0_factor
    else:
        from consph.schemes.constrained.base import Constrained
        from consph.schemes.constrained.params import ConstrainedParams
        sim = Constrained.build(s, ConstrainedParams(tol=1e-4))
    if init is not None:
        init(sim)
        sim.rates(*((sim.f, sim.drho) if scheme == "wcsph" else (sim.f,)))   # f^n of the new velocity
    return sim


def bench(scheme, scene_name, n_target, steps, warmup):
    """Per-step seconds of the whole step and of each stage, for one scheme, scene and size."""
    import consph.schemes.constrained.constraint_solver as cmod
    import consph.schemes.constrained.projection as pmod
    sim = make(scheme, scene_name, n_target)
    dt = sim.stable_dt()
    for _ in range(warmup):
        sim.step(dt)
    sw = Stopwatch()
    sw.wrap(sim.neighbours, "update", "neighbours")
    sw.wrap(sim, "rates", "RATES")
    if scheme == "constrained":
        sw.wrap(cmod, "density", "assembly")
        sw.wrap(pmod, "j_u", "assembly")
        sw.wrap(sim.solver, "operator", "assembly")
        sw.wrap(sim, "solve", "solve")
    per_step = []
    for _ in range(steps):
        sw.total = {}
        t0 = time.perf_counter()
        sim.step(dt)
        el = time.perf_counter() - t0
        st = {k: sw.total.get(k, float("nan") if (scheme == "wcsph" and k in ("assembly", "solve")) else 0.0)
              for k in STAGES}
        st["other"] = el - sum(v for v in st.values() if np.isfinite(v))
        per_step.append(dict(st, step_s=el))
    sw.restore()
    # the median step (by its total) and its own split: a step that another job on the machine
    # delayed does not count, and the shares of one step add up to 100 %
    out = dict(sorted(per_step, key=lambda p: p["step_s"])[len(per_step) // 2])
    total = out.pop("step_s")
    it = sim.summary().get("constraint_solver", {})
    return dict(scheme=scheme, scene=scene_name, N=sim.nf, dt=dt, step_s=total, us_ps=1e6 * total / sim.nf,
                iters=(it.get("cg_iters", 0) + it.get("vel_iters", 0)) / max(sim.n_steps, 1) if it else float("nan"),
                **out)


def table(rows):
    head = (f"{'scene':<7} {'scheme':<12} {'N':>7} {'dt (s)':>9} {'step ms':>9} {'us/p-step':>9} "
            + " ".join(f"{s + ' %':>12}" for s in STAGES + ("other",)) + f" {'iters/step':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        pct = [100.0 * r[s] / r["step_s"] for s in STAGES + ("other",)]
        lines.append(f"{r['scene']:<7} {r['scheme']:<12} {r['N']:>7} {r['dt']:>9.2e} {1e3 * r['step_s']:>9.2f} {r['us_ps']:>9.3f} "
                     + " ".join(f"{p:>12.1f}" if np.isfinite(p) else f"{'-':>12}" for p in pct)
                     + (f" {r['iters']:>10.1f}" if np.isfinite(r["iters"]) else f" {'-':>10}"))
    return lines


def exponents(rows):
    out = {}
    for s in dict.fromkeys((r["scene"], r["scheme"]) for r in rows):
        rs = [r for r in rows if (r["scene"], r["scheme"]) == s]
        if len(rs) < 2:
            continue
        n = np.log([r["N"] for r in rs])
        out[s] = {k: float(np.polyfit(n, np.log([r[k] for r in rs]), 1)[0])
                  for k in ("step_s",) + STAGES if all(np.isfinite(r[k]) and r[k] > 0 for r in rs)}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1e3,1e4,1e5", help="particle counts, comma separated")
    ap.add_argument("--schemes", default="wcsph,constrained")
    ap.add_argument("--scenes", default="box,column", help="scenes of bench_constrained.SCENES")
    ap.add_argument("--steps", type=int, default=5, help="timed steps per (scheme, size)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps first (compilation)")
    a = ap.parse_args(argv)
    import numba
    sizes = [int(float(v)) for v in a.sizes.split(",")]
    print(f"# scenes of bench_constrained.SCENES, cubic spline, h = 1.3 dx; numba threads = {numba.get_num_threads()}; "
          f"{a.warmup} warm-up + {a.steps} timed steps; stage shares are exclusive times")
    rows = []
    try:
        for sc in a.scenes.split(","):
            for n in sizes:                       # sizes outer: the schemes alternate in time
                for s in a.schemes.split(","):
                    rows.append(bench(s, sc, n, a.steps, a.warmup))
                    print(f"# {sc} {s} N={rows[-1]['N']}: {rows[-1]['us_ps']:.3f} us/particle-step", flush=True)
    except (ImportError, AttributeError, TypeError, KeyError) as exc:
        # the single-scheme scripts changed their interface: fall back to running them
        print(f"# bench_all: {exc!r}; running the single-scheme benchmarks instead", flush=True)
        for script in ("bench_wcsph.py", "bench_constrained.py"):
            subprocess.run([sys.executable, os.path.join(HERE, script)], check=False)
        return 1
    print("\n".join(table(rows)))
    for (sc, s), k in exponents(rows).items():
        print(f"# {sc} {s}: step time ~ N^{k.get('step_s', float('nan')):.2f}; "
              + ", ".join(f"{st} ~ N^{v:.2f}" for st, v in k.items() if st != "step_s"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
