"""The 3D dam break (SPHERIC Test 2) with our WCSPH beside PySPH's, alternating: fluid particle-steps/s and
pair interactions/s, of whole runs and of the steps alone.

- consph: ``consph run dam-break-3d --scheme wcsph --resolution N`` (cubic spline, h = 1.3 dx, support
  2.6 dx; the case's defaults: Antuono delta-SPH, alpha = 0.02, Adami walls 3 layers, Monaghan's
  boundary force D = 5 g h_col), the same with ``--set diffusion=molteni`` (no density-gradient pass),
  and with ``--set wall_repulsion=0`` (no boundary force); the rate is n_fluid x steps over
  metrics.json's ``stepping_time_s``;
- PySPH 1.0b2's ``dam_break_3d`` example at dx = 0.55 / N (WCSPH, Tait EOS, Wendland quintic, h = 1.3
  dx, support 2.6 dx, alpha = 0.25, one boundary layer, EPEC); the rate is n_fluid x steps over the
  "Run took" time of its log (its Cython compilation is in "Setup took", outside).

The two whole-run rates count different things: ours includes building the scene and the scheme (the
viscous time-step limit's 60 power iterations among them), PySPH's "Run took" excludes its setup.  With
``--t-end2`` each code also runs to that later time, and the steps' rate is the difference of the two runs,
n_fluid x (steps_2 - steps_1) / (time_2 - time_1), the same measure for both codes: what the stepping
costs without either code's setup.

Pairs: the fluid rows' pairs within the kernel support (2.6 dx for both), counted on each code's last
state (ours: final.npz; PySPH: its last output file) with consph's neighbour module; pair interactions/s
= rate x pairs per fluid particle.  A 3D kernel has about 3.5x the 2D pairs.

    python benchmarks/bench_peers3d.py [--peers /tmp/peers] [--resolution 20] [--t-end 0.02] [--t-end2 0.06]
                                       [--repeats 2] [--codes wcsph,molteni,noforce,pysph]
"""
import argparse
import glob
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# the environment this script was started with, before importing consph sets OMP_WAIT_POLICY: the peers and
# --base trees run as a user would start them, our tree sets its own
LAUNCH_ENV = dict(os.environ)

import numpy as np

from consph.sph.neighbours import Box, build


def env_threads(n):
    return dict(LAUNCH_ENV, NUMBA_NUM_THREADS=str(n), OMP_NUM_THREADS=str(n))


def pairs_per_fluid(x, nf, radius):
    """Mean number of particles within ``radius`` of each of the first ``nf`` rows of ``x`` (n, 3)."""
    lo, hi = x.min(axis=0) - 2 * radius, x.max(axis=0) + 2 * radius
    nl = build(x, Box.make(lo, hi, (False,) * 3), radius)
    return float(nl.offsets[nf]) / nf


def consph(resolution, t_end, threads, work, extra=()):
    out = Path(work) / "consph"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "consph.run.cli", "run", "dam-break-3d", "--scheme", "wcsph", "--resolution",
           str(resolution), "--t-end", str(t_end), "--out", str(out), "--quiet", *extra]
    subprocess.run(cmd, check=True, env=env_threads(threads), capture_output=True)
    m = json.loads((out / "metrics.json").read_text())
    with np.load(out / "final.npz") as z:                # scene order: fluid rows first
        x, nf = z["x"], int(np.count_nonzero(z["kind"] == 0))
    dx = 0.55 / resolution
    return (m["n_fluid"] * m["n_steps"] / m["stepping_time_s"], pairs_per_fluid(x, nf, 2.6 * dx), m["n_fluid"],
            m["n_steps"], m["stepping_time_s"])


def pysph(peers, resolution, t_end, threads, work):
    py = Path(peers) / "venv" / "bin" / "python"
    example = next(Path(peers, "venv", "lib").glob("python3*/site-packages/pysph/examples/dam_break_3d.py"))
    out = Path(work) / "pysph"
    shutil.rmtree(out, ignore_errors=True)
    env = dict(env_threads(threads), HOME=f"{peers}/home", MPLCONFIGDIR=f"{peers}/home/mpl")
    dx = 0.55 / resolution
    cmd = [str(py), str(example), "--dx", str(dx), "--tf", str(t_end), "--pfreq", "100000", "-d", str(out)]
    if threads > 1:
        cmd.append("--openmp")
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=work)
    text = p.stdout + p.stderr + "".join(Path(f).read_text() for f in glob.glob(str(out / "*.log")))
    took = re.findall(r"Run took:?\s*([0-9.]+)\s*secs", text)
    nf = re.findall(r"fluid:\s*(\d+)", text)
    if p.returncode != 0 or not took or not nf:
        raise RuntimeError(f"PySPH run failed or no 'Run took' in its log:\n{text[-2000:]}")
    files = sorted(glob.glob(str(out / "*.hdf5")), key=lambda f: int(re.search(r"_(\d+)\.hdf5$", f).group(1)))
    n_steps = int(re.search(r"_(\d+)\.hdf5$", files[-1]).group(1))
    npz = out / "positions.npz"          # read with PySPH's interpreter (h5py is its dependency, not ours)
    subprocess.run([str(py), "-c", "import sys, h5py, numpy as np; f = h5py.File(sys.argv[1], 'r')['particles']; "
                    "np.savez(sys.argv[2], x=np.concatenate([np.column_stack([f[n]['arrays'][c][:] for c in 'xyz']) "
                    "for n in ('fluid', 'boundary', 'obstacle')]))", files[-1], str(npz)], check=True, env=env)
    with np.load(npz) as z:
        x = z["x"]
    nf = int(nf[0])
    return nf * n_steps / float(took[-1]), pairs_per_fluid(x, nf, 2.6 * dx), nf, n_steps, float(took[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peers", default=os.environ.get("PEERS", "/tmp/peers"))
    ap.add_argument("--resolution", type=int, default=20)
    ap.add_argument("--t-end", type=float, default=0.02)
    ap.add_argument("--t-end2", type=float, default=None, help="a second, later end time: the steps' rate")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--codes", default="wcsph,molteni,noforce,pysph",
                    help="which runs, comma-separated: wcsph (our default), molteni, noforce, pysph")
    a = ap.parse_args(argv)
    wanted = [c.strip() for c in a.codes.split(",") if c.strip()]
    keys = {"wcsph": "consph WCSPH", "molteni": "consph Molteni", "noforce": "consph no force", "pysph": "PySPH WCSPH"}
    unknown = sorted(set(wanted) - set(keys))
    if unknown or "wcsph" not in wanted:
        ap.error(f"--codes {a.codes!r}: one of {', '.join(keys)} each, wcsph among them (the ratios are to it)")
    py = Path(a.peers) / "venv" / "bin" / "python"
    codes = {"consph WCSPH": lambda w, t: consph(a.resolution, t, a.threads, w),
             "consph Molteni": lambda w, t: consph(a.resolution, t, a.threads, w, ("--set", "diffusion=molteni")),
             "consph no force": lambda w, t: consph(a.resolution, t, a.threads, w, ("--set", "wall_repulsion=0"))}
    if py.exists() and subprocess.run([str(py), "-c", "import pysph"], capture_output=True).returncode == 0:
        codes["PySPH WCSPH"] = lambda w, t: pysph(a.peers, a.resolution, t, a.threads, w)
    else:
        print(f"PySPH: not installed under {a.peers} (skipped)")
    codes = {name: fn for name, fn in codes.items() if name in {keys[c] for c in wanted}}
    work = tempfile.mkdtemp(prefix="peers3d-")
    res = {name: [] for name in codes}
    steps = {name: [] for name in codes}
    try:
        for k in range(a.repeats):
            for name, fn in codes.items():
                rate, pairs, nf, n1, t1 = fn(work, a.t_end)
                res[name].append((rate, pairs, nf))
                print(f"repeat {k + 1}: {name:15s} {nf} fluid, {rate / 1e6:.3f} M fluid particle-steps/s, "
                      f"{pairs:.1f} pairs per fluid particle, {rate * pairs / 1e6:.1f} M pair interactions/s",
                      flush=True)
                if a.t_end2:
                    _, pairs2, _, n2, t2 = fn(work, a.t_end2)
                    steps[name].append((nf * (n2 - n1) / (t2 - t1), pairs2, t1 - n1 * (t2 - t1) / (n2 - n1)))
                    print(f"          {name:15s} to {a.t_end2:g} s: steps {n1} -> {n2}, {t1:.1f} -> {t2:.1f} s; "
                          f"steps alone {steps[name][-1][0] / 1e6:.3f} M fluid particle-steps/s, "
                          f"{steps[name][-1][0] * pairs2 / 1e6:.1f} M pair interactions/s", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)

    def table(title, rs):
        ours = statistics.median(r[0] for r in rs["consph WCSPH"])
        ours_pairs = statistics.median(r[0] * r[1] for r in rs["consph WCSPH"])
        print(title)
        for name, r in rs.items():
            rates, prs = [v[0] for v in r], [v[0] * v[1] for v in r]
            print(f"  {name:14s} {min(rates) / 1e6:.3f} / {statistics.median(rates) / 1e6:.3f} M fluid particle-steps/s "
                  f"(ours / this {ours / statistics.median(rates):.2f}); {min(prs) / 1e6:.1f} / "
                  f"{statistics.median(prs) / 1e6:.1f} M pairs/s (ours / this {ours_pairs / statistics.median(prs):.2f})")

    table(f"\nN = {a.resolution}, t_end = {a.t_end:g} s, {a.threads} thread(s), whole runs: min / median; our ratio "
          "(median/median)", res)
    if a.t_end2:
        table(f"steps alone (runs to {a.t_end:g} and {a.t_end2:g} s):", steps)
        for name, r in steps.items():
            print(f"  {name:14s} time outside the steps (intercept): median {statistics.median(v[2] for v in r):.1f} s")


if __name__ == "__main__":
    main()
