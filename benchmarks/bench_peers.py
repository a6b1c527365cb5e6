"""The 2D dam break with our WCSPH beside the peer codes' WCSPH, alternating, in fluid particle-steps/s.

Codes (each skipped with a note when not installed; install recipe: benchmarks/README.md, "Peer codes"):

- consph WCSPH, ``consph run dam-break --scheme wcsph --resolution 133`` (8,778 fluid particles,
  the case defaults: Antuono et al. 2010 delta-SPH, delta 0.1, cubic spline, h = 1.3 dx), and the
  same with ``--set diffusion=molteni`` (Molteni & Colagrossi 2009); the rate is n_fluid x steps
  over metrics.json's ``stepping_time_s`` (wall time less numba's compilations);
- PySPH 1.0b2's ``dam_break_2d`` example at dx = 0.015 (8,978 fluid particles; WCSPH, Tait EOS,
  Wendland quintic kernel, alpha = 0.1, no delta-SPH), ``benchmarks/peers/pysph_dam_break_2d.py``;
  the rate is n_fluid x steps over the "Run took" time of its log;
- SPlisHSPlasH 2.19's 2D WCSPH (``DamBreakModel_2D``, 9,025 fluid particles, r = 0.0078125;
  summation density, no density diffusion, volume-map boundaries), headless through pysplishsplash;
  the rate is its stepping loop's.

Each repeat runs every code once (A, B, C, A, B, C), one thread unless ``--threads``; printed: the
min and median per code and end time, and our ratio to each peer (median over median).

    python benchmarks/bench_peers.py [--peers /tmp/peers] [--t-end 0.1,0.3] [--repeats 2] [--threads 1]
                                     [--base REF] [--no-molteni]

``--base REF``: our WCSPH at commit REF too (a git worktree, run as tools/bitcompare.py runs a tree), in the
same alternation: before and after a change, beside the peers.

``--ratios``: instead, the incompressible / WCSPH whole-run wall-time ratio within each code (issue 15),
alternating, ``--repeats`` times: consph's constrained scheme (formulations projection, spook, df, df_lps) over its
WCSPH on the dam break at N = 40 to its end (metrics.json wall_time_s); PySPH's dam_break_2d with
``--scheme sisph`` over ``wcsph`` (dx = 0.03, t = 0.5 s, "Run took"); SPlisHSPlasH's DFSPH over its WCSPH
(14,161 particles, t = 0.5 s, the run's wall time).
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

HERE = Path(__file__).resolve().parent
SHARED = HERE / "peers"                 # the install script and the peers' drivers


def env_threads(n):
    return dict(LAUNCH_ENV, NUMBA_NUM_THREADS=str(n), OMP_NUM_THREADS=str(n))


def consph(t_end, threads, work, extra=(), tree=None):
    """Our rate; ``tree``: another checkout (a worktree of --base) run through tools/bitcompare.py's launcher."""
    out = Path(work) / "consph"
    shutil.rmtree(out, ignore_errors=True)
    args = ["run", "dam-break", "--scheme", "wcsph", "--resolution", "133", "--t-end", str(t_end), "--out", str(out),
            "--quiet", *extra]
    env = env_threads(threads)
    if tree is None:
        cmd = [sys.executable, "-m", "consph.run.cli", *args]
    else:
        import bitcompare as bc
        cmd = [sys.executable, "-c", bc.LAUNCHER, *args]
        env.update(PYTHONPATH=str(tree), BITCOMPARE_TREE=str(tree))
    subprocess.run(cmd, check=True, env=env, capture_output=True, cwd=str(tree) if tree else None)
    m = json.loads((out / "metrics.json").read_text())
    return m["n_fluid"] * m["n_steps"] / m["stepping_time_s"]


def pysph(peers, t_end, threads, work):
    py = Path(peers) / "venv" / "bin" / "python"
    driver = SHARED / "pysph_dam_break_2d.py"
    out = Path(work) / "pysph"
    shutil.rmtree(out, ignore_errors=True)
    env = dict(env_threads(threads), HOME=f"{peers}/home", MPLCONFIGDIR=f"{peers}/home/mpl")
    cmd = [str(py), str(driver), "--dx", "0.015", "--tf", str(t_end), "--pfreq", "100000", "-d", str(out)]
    if threads > 1:
        cmd.append("--openmp")
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=work)
    text = p.stdout + p.stderr + "".join(Path(f).read_text() for f in glob.glob(str(out / "*.log")))
    took = re.findall(r"Run took:?\s*([0-9.]+)\s*secs", text)
    if p.returncode != 0 or not took:
        raise RuntimeError(f"PySPH run failed or no 'Run took' in its log:\n{text[-2000:]}")
    n_steps = _pysph_steps(out, text)
    return 8978 * n_steps / float(took[-1])


def _pysph_steps(out, text):
    """The step count of a PySPH run: the iteration number of its last output file (``NAME_ITER.hdf5``;
    with --pfreq beyond the run it writes only the first and the last)."""
    its = [int(m.group(1)) for f in glob.glob(str(out / "*.hdf5")) for m in [re.search(r"_(\d+)\.hdf5$", f)] if m]
    if not its:
        raise RuntimeError(f"no output files of PySPH in {out}:\n{text[-1000:]}")
    return max(its)


def _splash_run(peers, scene_name, t_end, threads, work):
    """One headless SPlisHSPlasH run of $PEERS/scenes/``scene_name`` to t_end: its RESULT dict (splash_bench.py)."""
    py = Path(peers) / "venv" / "bin" / "python"
    scene = Path(peers) / "scenes" / scene_name
    if not scene.exists():
        subprocess.run([str(py), str(SHARED / "splash_scenes.py")], check=True, env=dict(os.environ, PEERS=str(peers)),
                       capture_output=True)
    models = Path(peers) / "models"             # the scenes name their meshes as ../models/... from their folder
    if not models.exists():
        models.symlink_to(Path(peers) / "venv" / "bin" / "data" / "models")
    lib = "/lib/x86_64-linux-gnu"
    env = dict(env_threads(threads), LD_PRELOAD=f"{lib}/libGLdispatch.so.0 {lib}/libOpenGL.so.0 {lib}/libGLX.so.0 "
                                                 f"{lib}/libGL.so.1")
    out = Path(work) / ("splash_" + scene.stem)
    shutil.rmtree(out, ignore_errors=True)
    p = subprocess.run([str(py), str(SHARED / "splash_bench.py"), str(scene), str(t_end), str(out)], env=env,
                       capture_output=True, text=True)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    if p.returncode != 0 or not line:
        raise RuntimeError(f"SPlisHSPlasH run of {scene.name} failed:\n{(p.stdout + p.stderr)[-2000:]}")
    return json.loads(line[-1][7:])


def splash(peers, t_end, threads, work):
    return _splash_run(peers, "DamBreak2D_WCSPH_r0078.json", t_end, threads, work)["particle_steps_per_s"]


# ----------------------------------------------------------------------------- incompressible / WCSPH, same code
def consph_wall(scheme, sets, threads, work, N=40):
    """Whole-run wall time (s, metrics.json wall_time_s) of ``consph run dam-break`` at resolution N to its end."""
    out = Path(work) / "consph_ratio"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "consph.run.cli", "run", "dam-break", "--scheme", scheme, "--resolution", str(N),
           "--out", str(out), "--quiet", *[a for kv in sets for a in ("--set", kv)]]
    subprocess.run(cmd, check=True, env=env_threads(threads), capture_output=True)
    return json.loads((out / "metrics.json").read_text())["wall_time_s"]


def pysph_wall(peers, scheme, threads, work, dx=0.03, t_end=0.5):
    """PySPH's dam_break_2d with ``--scheme`` at dx, to t_end: its "Run took" (s)."""
    py = Path(peers) / "venv" / "bin" / "python"
    out = Path(work) / f"pysph_{scheme}"
    shutil.rmtree(out, ignore_errors=True)
    env = dict(env_threads(threads), HOME=f"{peers}/home", MPLCONFIGDIR=f"{peers}/home/mpl")
    cmd = [str(py), str(SHARED / "pysph_dam_break_2d.py"), "--scheme", scheme, "--dx", str(dx), "--tf", str(t_end),
           "--pfreq", "100000", "-d", str(out)]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=work)
    text = p.stdout + p.stderr + "".join(Path(f).read_text() for f in glob.glob(str(out / "*.log")))
    took = re.findall(r"Run took:?\s*([0-9.]+)\s*secs", text)
    if p.returncode != 0 or not took:
        raise RuntimeError(f"PySPH {scheme} failed or no 'Run took':\n{text[-2000:]}")
    return float(took[-1])


def splash_wall(peers, method, threads, work, tag="r00625", t_end=0.5):
    """SPlisHSPlasH's 2D dam break (``method`` DFSPH or WCSPH, 14,161 particles at r00625) to t_end: the run's
    wall time (s)."""
    return _splash_run(peers, f"DamBreak2D_{method}_{tag}.json", t_end, threads, work)["total_run_s"]


def ratios(a, have_pysph, have_splash):
    """The incompressible / WCSPH whole-run wall-time ratio of each code, runs alternating, medians."""
    pairs = {f"consph {f} / WCSPH (dam break N = 40)": (
                 lambda w, f=f: consph_wall("constrained", [f"formulation={f}"], a.threads, w),
                 lambda w: consph_wall("wcsph", [], a.threads, w))
             for f in ("projection", "spook", "df", "df_lps")}
    if have_pysph:
        pairs["PySPH SISPH / WCSPH (dam_break_2d, dx = 0.03, t = 0.5 s)"] = (
            lambda w: pysph_wall(a.peers, "sisph", a.threads, w), lambda w: pysph_wall(a.peers, "wcsph", a.threads, w))
    if have_splash:
        pairs["SPlisHSPlasH DFSPH / WCSPH (14,161 particles, t = 0.5 s)"] = (
            lambda w: splash_wall(a.peers, "DFSPH", a.threads, w), lambda w: splash_wall(a.peers, "WCSPH", a.threads, w))
    work = tempfile.mkdtemp(prefix="peers-")
    try:
        res = {name: ([], []) for name in pairs}
        for k in range(a.repeats):
            for name, (inc, wc) in pairs.items():
                ti, tw = inc(work), wc(work)
                res[name][0].append(ti)
                res[name][1].append(tw)
                print(f"repeat {k + 1}: {name:58s} {ti:8.2f} s / {tw:8.2f} s = {ti / tw:.2f}", flush=True)
        print(f"\nincompressible / WCSPH whole-run wall time, {a.threads} thread(s), median (min .. max ratio)")
        for name, (ti, tw) in res.items():
            r = [x / y for x, y in zip(ti, tw)]
            print(f"  {name:58s} {statistics.median(ti) / statistics.median(tw):.2f} ({min(r):.2f} .. {max(r):.2f})")
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peers", default=os.environ.get("PEERS", "/tmp/peers"))
    ap.add_argument("--t-end", default="0.1,0.3")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--ratios", action="store_true", help="the incompressible / WCSPH whole-run wall-time ratio of "
                    "each code instead of the WCSPH rates")
    ap.add_argument("--base", default=None, help="also run our WCSPH (Antuono) at this commit (a git worktree)")
    ap.add_argument("--no-molteni", action="store_true", help="leave out our Molteni run")
    a = ap.parse_args(argv)
    py = Path(a.peers) / "venv" / "bin" / "python"
    codes = {"consph WCSPH (Antuono)": lambda t, w: consph(t, a.threads, w)}
    if not a.no_molteni:
        codes["consph WCSPH (Molteni)"] = lambda t, w: consph(t, a.threads, w, ("--set", "diffusion=molteni"))
    made = []
    if a.base:
        sys.path.insert(0, str(HERE.parent / "tools"))
        import bitcompare as bc
        base_tree = Path(tempfile.mkdtemp(prefix="peers-base-")) / "tree"
        bc.make_worktree(a.base, base_tree, made)
        codes = {f"consph base {a.base} (Antuono)": lambda t, w: consph(t, a.threads, w, tree=base_tree), **codes}
    if py.exists() and subprocess.run([str(py), "-c", "import pysph"], capture_output=True).returncode == 0:
        codes["PySPH WCSPH"] = lambda t, w: pysph(a.peers, t, a.threads, w)
    else:
        print(f"PySPH: not installed under {a.peers} (skipped)")
    if py.exists() and subprocess.run([str(py), "-c", "import importlib.util as u; "
                                       "assert u.find_spec('pysplishsplash')"], capture_output=True).returncode == 0:
        codes["SPlisHSPlasH WCSPH"] = lambda t, w: splash(a.peers, t, a.threads, w)
    else:
        print(f"SPlisHSPlasH: not installed under {a.peers} (skipped)")
    if a.ratios:
        return ratios(a, "PySPH WCSPH" in codes, "SPlisHSPlasH WCSPH" in codes)
    from bench_passes import bandwidth        # the machine's stream bandwidth, beside the rates it bounds
    print(f"stream bandwidth (numpy copy of 256 MB, one thread): {bandwidth() / 1e9:.1f} GB/s", flush=True)
    work = tempfile.mkdtemp(prefix="peers-")
    try:
        for t in (float(v) for v in a.t_end.split(",")):
            res = {name: [] for name in codes}
            for k in range(a.repeats):
                for name, fn in codes.items():
                    rate = fn(t, work)
                    res[name].append(rate)
                    print(f"t_end {t:g} repeat {k + 1}: {name:24s} {rate / 1e6:.3f} M fluid particle-steps/s",
                          flush=True)
            ours = statistics.median(res["consph WCSPH (Antuono)"])
            print(f"\nt_end = {t:g} s, {a.threads} thread(s): min / median M fluid particle-steps/s, our ratio")
            for name, r in res.items():
                med = statistics.median(r)
                print(f"  {name:24s} {min(r) / 1e6:.3f} / {med / 1e6:.3f}   consph (Antuono) / this: {ours / med:.2f}")
            print()
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if made:
            bc.remove_worktrees(made)


if __name__ == "__main__":
    main()
