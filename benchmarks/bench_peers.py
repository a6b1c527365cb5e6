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


def _splash_run(peers, scene_name, t_end, threads, work, dump=None):
    """One headless SPlisHSPlasH run of $PEERS/scenes/``scene_name`` to t_end: its RESULT dict (splash_bench.py);
    ``dump``: a .npz path for its final fluid state."""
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
    p = subprocess.run([str(py), str(SHARED / "splash_bench.py"), str(scene), str(t_end), str(out),
                        *([str(dump)] if dump else [])], env=env, capture_output=True, text=True)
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


SWEEPS = {}     # SPlisHSPlasH DFSPH's sweeps per step (density, divergence) of each ratio run


def splash_wall(peers, method, threads, work, tag="r00625", t_end=0.5):
    """SPlisHSPlasH's 2D dam break (``method`` DFSPH or WCSPH, 14,161 particles at r00625) to t_end: the run's
    wall time (s); DFSPH's sweeps per step go to SWEEPS."""
    res = _splash_run(peers, f"DamBreak2D_{method}_{tag}.json", t_end, threads, work)
    if "dens_sweeps_per_step" in res:
        SWEEPS.setdefault(method, []).append((res["dens_sweeps_per_step"], res["div_sweeps_per_step"]))
    return res["total_run_s"]


def splash_still_tank(peers, threads, work, t_end=15.145):
    """SPlisHSPlasH DFSPH's still tank (StillTank2D_DFSPH_N20.json, splash_scenes.py: consph's ``hydrostatic``
    tank at N = 20, 2 m x 0.9 m, dx = 0.045 m) to t_end (s; consph's t_end, T = t sqrt(g / H) = 50) by consph's
    measure (consph.cases.tank.Tank.pressure_errors): over the fluid below y_s - 3h (h = 1.3 dx, consph's, for
    the same band; y_s the mean of each dx-wide column's highest centre + dx/2), the raw per-particle and the
    row-averaged |p - rho0 g (H - y)| / (rho0 g H), H the depth by weight M / (rho0 L).  Its pressure is
    p = (p / rho^2) rho^2 / rho0 from the density solve's field (TimeStepDFSPH.cpp's pressure accelerations use
    V_j = m_j / rho0, so the field is rho0 p / rho^2), stored times dt^2; rows are bins dx high about
    SPlisHSPlasH's layers (y = k dx).  Returns the measures and the run's RESULT."""
    import numpy as np
    dump = Path(work) / "still_tank.npz"
    res = _splash_run(peers, "StillTank2D_DFSPH_N20.json", t_end, threads, work, dump=dump)
    d = np.load(dump)
    rho0, g, L, dx = 1000.0, 9.81, 2.0, 0.045
    x, rho = d["x"], d["rho"]
    y = x[:, 1] - 0.0                                  # the floor at y = 0 (the box's lower face)
    H = float(d["mass"].sum()) / (rho0 * L)
    p = d["p_rho2_dt2"] / float(d["dt"]) ** 2 * rho ** 2 / rho0
    pv = d["pv_rho2_dt"] / float(d["dt"]) * rho ** 2 / rho0
    cols = np.floor((x[:, 0] + 1.0) / dx).astype(int)
    top = np.array([y[cols == c].max() + dx / 2 for c in np.unique(cols)])
    ys = float(top.mean())
    below = y < ys - 3.0 * 1.3 * dx
    err = (p - rho0 * g * (H - y))[below] / (rho0 * g * H)
    rows = np.floor(y[below] / dx + 0.5).astype(int)
    cnt = np.bincount(rows)
    row_err = np.bincount(rows, weights=err)[cnt > 0] / cnt[cnt > 0]
    # the same with H = y_s (the measured surface: SPlisHSPlasH's volume-map walls keep the fluid about dx from each
    # wall, so the depth by weight over L is short of the surface), and the RMS about each row's mean (noise alone)
    err_s = (p - rho0 * g * (ys - y))[below] / (rho0 * g * H)
    row_s = np.bincount(rows, weights=err_s)[cnt > 0] / cnt[cnt > 0]
    within = err - (np.bincount(rows, weights=err) / np.maximum(cnt, 1))[rows]
    return dict(H_by_weight=H, surface_mean=ys, p_err_rms_below3h=float(np.sqrt(np.mean(err ** 2))),
                p_err_max_below3h=float(np.abs(err).max()), p_err_rowavg_max_below3h=float(np.abs(row_err).max()),
                p_err_rms_below3h_H_surface=float(np.sqrt(np.mean(err_s ** 2))),
                p_err_rowavg_max_below3h_H_surface=float(np.abs(row_s).max()),
                p_rms_about_row_means=float(np.sqrt(np.mean(within ** 2))),
                pv_over_rho0gH_rms=float(np.sqrt(np.mean(pv[below] ** 2))) / (rho0 * g * H),
                vmax=res["vmax"], steps=res["steps"], dens_sweeps_per_step=res.get("dens_sweeps_per_step"),
                div_sweeps_per_step=res.get("div_sweeps_per_step"), total_run_s=res["total_run_s"])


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
        for method, sw in SWEEPS.items():
            print(f"  SPlisHSPlasH {method} sweeps per step, density / divergence: "
                  f"{statistics.median(s[0] for s in sw):.2f} / {statistics.median(s[1] for s in sw):.2f}")
        if have_splash:
            st = splash_still_tank(a.peers, a.threads, work)
            print("  SPlisHSPlasH DFSPH still tank (N = 20, t = 15.145 s), consph's measure: " +
                  ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in st.items()))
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
