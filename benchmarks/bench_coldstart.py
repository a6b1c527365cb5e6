"""The first run after a fresh install, as a user waits for it: ``consph run dam-break`` from a
cold numba cache, a base commit against the working tree, alternating.

Each run is a new process with a fresh, empty ``NUMBA_CACHE_DIR`` (a cache wipe: every jitted
function compiles, as after ``pip install``), the default main job (constrained scheme, N = 40,
to T = 3.5), one numba thread unless ``--threads``.  Printed per run: the process's wall time and,
where the tree writes it (after the restructure), metrics.json's ``compile_time_s`` and
``stepping_time_s``; then the median of each side.  A warm run (the cache kept) closes each side.

    python benchmarks/bench_coldstart.py --base c5513fc --repeats 3
    python benchmarks/bench_coldstart.py --head-only --args "--resolution 8 --t-end 0.01"

The trees are run as tools/bitcompare.py runs them (a git worktree for the base, PYTHONPATH, the
editable install's finder removed), so each side's modules come from its own tree.
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))
import bitcompare as bc  # noqa: E402  (the tree launcher and worktree helpers)


def one(tree, args, cache, threads, out):
    env = dict(os.environ, PYTHONPATH=str(tree), BITCOMPARE_TREE=str(tree), NUMBA_CACHE_DIR=str(cache),
               NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-c", bc.LAUNCHER, "run", "dam-break", *args, "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=str(tree), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"run failed in {tree}:\n{p.stderr[-3000:]}")
    m = json.loads((Path(out) / "metrics.json").read_text())
    return dict(wall=wall, compile=m.get("compile_time_s"), stepping=m.get("stepping_time_s"),
                n_compilations=(m.get("compile") or {}).get("n_compilations"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="HEAD", help="base commit (a git worktree); default HEAD")
    ap.add_argument("--head-only", action="store_true", help="only the working tree")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--args", default="", help="extra arguments of consph run dam-break, e.g. '--resolution 8'")
    a = ap.parse_args(argv)
    extra = a.args.split()
    tmp = Path(tempfile.mkdtemp(prefix="coldstart-"))
    made = []
    try:
        sides = [("head", REPO)]
        if not a.head_only:
            base = tmp / "base-tree"
            bc.make_worktree(a.base, base, made)
            sides.insert(0, ("base", base))
        res = {name: [] for name, _ in sides}
        for k in range(a.repeats):
            for name, tree in sides:
                cache = tmp / f"cache-{name}-{k}"
                r = one(tree, extra, cache, a.threads, tmp / f"out-{name}-{k}")
                res[name].append(r)
                print(f"{name} cold {k + 1}: wall {r['wall']:6.1f} s  compile {r['compile']}  stepping "
                      f"{r['stepping']}  compilations {r['n_compilations']}", flush=True)
                if k < a.repeats - 1:
                    shutil.rmtree(cache, ignore_errors=True)
        for name, tree in sides:
            r = one(tree, extra, tmp / f"cache-{name}-{a.repeats - 1}", a.threads, tmp / f"out-{name}-warm")
            print(f"{name} warm: wall {r['wall']:6.1f} s  compile {r['compile']}  compilations {r['n_compilations']}")
        for name, _ in sides:
            w = [r["wall"] for r in res[name]]
            line = f"{name}: cold wall median {statistics.median(w):.1f} s (min {min(w):.1f}, max {max(w):.1f})"
            c = [r["compile"] for r in res[name] if r["compile"] is not None]
            if c:
                line += f", compile median {statistics.median(c):.1f} s"
            print(line)
    finally:
        bc.remove_worktrees(made)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
