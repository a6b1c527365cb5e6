"""Where a dam-break step's time goes, pass by pass, for both schemes, against a roofline estimate.

The ``dam-break`` case (``--case``: another) at resolution N (default 133: about 8,800 fluid particles), built as
``consph run`` builds it, is run to ``--t-start`` (the flow developed), then ``--steps`` steps
are timed with every pass of the step wrapped in a stopwatch (the wrapped functions are looked
up in the modules that call them, so the step itself is unchanged).  Printed per pass: ms per
step, share of the step, and per fluid particle and per stored neighbour pair (ns).  The
neighbour lists' pairs per fluid row and the rebuild count are printed too.

Roofline (``--roofline``): a stream over the neighbour lists and the particle arrays bounds a
pass from below by bytes / bandwidth; the bandwidth is measured here with a numpy copy of
256 MB (one thread), the pass's bytes are counted per pair (index 8 B, the neighbour's x, v,
rho, p, m gathered: 2 dim 8 + 3 x 8 B when not in cache) and per row.

    python benchmarks/bench_passes.py [--case dam-break] [--resolution 133] [--t-start 0.1] [--steps 50] [--scheme both]
"""
import argparse
import time
from collections import defaultdict

import numba
import numpy as np

from consph.cases import CASES
from consph.schemes import get_scheme


class Stopwatch:
    """Wraps callables of modules or objects; accumulates their wall time per label (outermost only)."""

    def __init__(self):
        self.total = defaultdict(float)
        self.calls = defaultdict(int)
        self._saved = []
        self._depth = 0

    def wrap(self, owner, attr, label):
        fn = getattr(owner, attr)

        def timed(*a, **k):
            if self._depth:
                return fn(*a, **k)
            self._depth += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.total[label] += time.perf_counter() - t0
                self.calls[label] += 1
                self._depth -= 1

        self._saved.append((owner, attr, fn))
        setattr(owner, attr, timed)

    def restore(self):
        for owner, attr, fn in reversed(self._saved):
            setattr(owner, attr, fn)
        self._saved.clear()


def passes(sw, sim, scheme):
    """Wrap the passes of one step of ``sim``."""
    import consph.schemes.wcsph as W
    import consph.sph.neighbours as NB
    sw.wrap(sim.neighbours, "update", "neighbours (check, refresh, rebuild)")
    sw.wrap(NB, "build", "neighbours: rebuild")
    if scheme == "wcsph":
        mod = W
        for name, label in (("predict", "predictor"), ("correct", "corrector"), ("pressure_from_density", "EOS"),
                            ("extrapolate_walls", "walls (Adami)"), ("density_gradient", "Antuono density gradient"),
                            ("fluid_rates", "RATES"), ("check_state", "run checks")):
            sw.wrap(mod, name, label)
    else:
        import consph.schemes.constrained.base as C
        import consph.schemes.constrained.constraint_solver as S
        import consph.schemes.constrained.projection as P
        for name, label in (("extrapolate_walls", "walls (Adami)"), ("fluid_rates", "RATES"), ("check_state", "run checks")):
            sw.wrap(C, name, label)
        for name, label in (("predict", "predictor"), ("correct", "corrector"), ("j_pairs", "J v"), ("j_u", "J v")):
            sw.wrap(P, name, label)
        for name, label in (("density", "summation density"), ("minv_jt_pairs", "M^-1 J^T (corrections)")):
            sw.wrap(S, name, label)
        sw.wrap(S, "Operator", "operator (pair gradients, diagonal)")
        sw.wrap(sim.solver, "qp", "QP solves (MPRGP)")
        sw.wrap(sim.solver, "cg", "CG solves")
        if sim.params.formulation == "spook":
            import consph.schemes.constrained.spook as SP
            for name, label in (("mls_linear", "MLS fit of sigma"), ("wall_pressure", "wall multipliers (Adami)"),
                                ("advance", "positions"), ("j_u", "J v")):
                sw.wrap(SP, name, label)
            sw.wrap(sim.solver, "project_positions", "guard (position projection)")


def bandwidth():
    a = np.ones(32 * 1024 * 1024)
    b = np.empty_like(a)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2 * a.nbytes / best            # read + write


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="dam-break")
    ap.add_argument("--resolution", type=int, default=133)
    ap.add_argument("--t-start", type=float, default=0.1)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--scheme", default="both")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--roofline", action="store_true")
    a = ap.parse_args(argv)
    overrides = dict(kv.split("=", 1) for kv in a.set)
    c = CASES[a.case]
    bw = bandwidth() if a.roofline else None
    print(f"case {a.case}, threads = {numba.get_num_threads()}, N = {a.resolution}, t_start = {a.t_start}, overrides = "
          f"{overrides or 'none'}" + (f", stream bandwidth {bw / 1e9:.1f} GB/s" if bw else ""))
    for scheme in (("wcsph", "constrained") if a.scheme == "both" else (a.scheme,)):
        p = c.Params.from_overrides(overrides).for_scheme(scheme)
        sim = get_scheme(scheme).from_case(c.scene(p, a.resolution), p)
        while sim.t < a.t_start:
            sim.step(sim.stable_dt())
        nl = sim.neighbours.update(sim.x)
        nf, n = sim.nf, sim.m.size
        pairs_f = int(nl.offsets[nf])                      # stored pairs of the fluid rows
        pairs_all = int(nl.offsets[-1])
        sw = Stopwatch()
        passes(sw, sim, scheme)
        builds0 = sim.neighbours.n_builds
        steps = []
        for _ in range(a.steps):
            dt = sim.stable_dt()
            t0 = time.perf_counter()
            sim.step(dt)
            steps.append(time.perf_counter() - t0)
        sw.restore()
        total = sum(steps)
        ms = 1e3 * total / a.steps
        print(f"\n{scheme}: {nf} fluid + {n - nf} wall particles, {pairs_f / nf:.1f} list pairs per fluid row, "
              f"{(pairs_all - pairs_f) / max(n - nf, 1):.1f} per wall row; {sim.neighbours.n_builds - builds0} "
              f"rebuilds in {a.steps} steps; {ms:.2f} ms per step (median {1e3 * np.median(steps):.2f}), "
              f"{nf * a.steps / total / 1e6:.3f} M fluid particle-steps/s")
        print(f"  {'pass':40s} {'ms/step':>8} {'share':>6} {'ns/fluid':>9} {'ns/pair':>8}")
        named = 0.0
        for label, t in sorted(sw.total.items(), key=lambda kv: -kv[1]):
            per = t / a.steps
            if label != "neighbours: rebuild":
                named += t
            print(f"  {label:40s} {1e3 * per:8.3f} {100 * t / total:5.1f}% {1e9 * per / nf:9.1f} "
                  f"{1e9 * per / pairs_f:8.2f}")
        print(f"  {'rest (python, small arrays)':40s} {1e3 * (total - named) / a.steps:8.3f} "
              f"{100 * (total - named) / total:5.1f}%")
        if bw:
            dim = sim.x.shape[1]
            per_pair = 8 + (2 * dim * 8 + 3 * 8)            # index + the neighbour's x, v, rho, p, m
            t_min = pairs_f * per_pair / bw
            print(f"  roofline: one stream over the fluid rows' lists and gathered neighbours "
                  f"{pairs_f * per_pair / 1e6:.1f} MB -> >= {1e3 * t_min:.3f} ms per pass at {bw / 1e9:.1f} GB/s")


if __name__ == "__main__":
    main()
