#!/usr/bin/env python
"""Check that a change meant to keep behaviour is bit-identical to a base commit.

The base side is a detached git worktree of ``--base REF`` (default HEAD) in a temporary
directory; the head side is this repository's working tree (the one holding tools/), or a
second worktree of ``--head REF``.  Both sides run the same fixed set of CLI runs with the
same interpreter (sys.executable), ``PYTHONPATH=<tree root>`` prepended so that ``import
consph`` resolves to that tree (checked once per tree before any run), each run into a fresh
output directory, base and head alternately.  Every array in the two ``final.npz`` files is
then compared bit for bit (dtype, shape and raw bytes, so NaNs compare equal to NaNs).

Exit status: 0 when every run is identical, 1 when any differs or fails, 2 on bad usage or
when a worktree cannot be made.

    python tools/bitcompare.py                       # HEAD vs the working tree
    python tools/bitcompare.py --base main~3 --runs taylor-green poiseuille/wcsph
    python tools/bitcompare.py --base HEAD --head HEAD   # self-check: must be identical
"""
import argparse
import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent

# (case, scheme, extra CLI arguments[, label]); the run's name is CASE/LABEL, the label defaulting to the scheme
RUNS = [
    ("dam-break", "wcsph", ["--resolution", "40"]),
    ("dam-break", "constrained", ["--resolution", "40"]),
    ("dam-break", "constrained", ["--resolution", "20", "--set", "formulation=spook"], "spook"),
    ("poiseuille", "wcsph", ["--resolution", "20", "--t-end", "0.1"]),
    ("poiseuille", "constrained", ["--resolution", "20", "--t-end", "0.1"]),
    ("taylor-green", "wcsph", ["--resolution", "30", "--t-end", "0.5"]),
    ("taylor-green", "constrained", ["--resolution", "30", "--t-end", "0.5"]),
    ("wavemaker", "wcsph", ["--resolution", "8", "--t-end", "1"]),
    ("wavemaker", "constrained", ["--resolution", "8", "--t-end", "1"]),
    ("hydrostatic", "wcsph", ["--resolution", "8", "--t-end", "1"]),
    ("hydrostatic", "constrained", ["--resolution", "8", "--t-end", "1"]),
    ("dam-break-3d", "wcsph", ["--resolution", "8", "--t-end", "0.3"]),
    ("dam-break-3d", "constrained", ["--resolution", "8", "--t-end", "0.3"]),
]
RUNS = [r if len(r) == 4 else (*r, r[1]) for r in RUNS]


# Shared start of the child programs.  The venv's editable install of the working tree puts a finder
# on sys.meta_path that maps *any* consph.X missing from the PYTHONPATH tree to the working tree (for
# example consph.run when the base commit predates it), which would silently mix the two trees; the
# prelude removes it (and its path hook), so every consph module comes from BITCOMPARE_TREE, and
# outside_modules() lists any that still did not.
PRELUDE = r"""
import sys, os, importlib, inspect
TREE = os.path.realpath(os.environ["BITCOMPARE_TREE"])
sys.meta_path[:] = [f for f in sys.meta_path if not str(getattr(f, "__module__", "")).startswith("__editable__")]
sys.path_hooks[:] = [h for h in sys.path_hooks if not str(getattr(h, "__module__", "")).startswith("__editable__")]
sys.path_importer_cache.clear()

def outside_modules():
    bad = []
    for name, mod in list(sys.modules.items()):
        if name == "consph" or name.startswith("consph."):
            f = getattr(mod, "__file__", None)
            for p in ([f] if f else list(getattr(mod, "__path__", []) or [])):
                if not os.path.realpath(p).startswith(TREE + os.sep):
                    bad.append(f"{name} from {p}")
    return bad

def cli_module():
    # consph.run.cli after the restructure, consph.cli before; only a *missing* module falls back
    try:
        return importlib.import_module("consph.run.cli")
    except ModuleNotFoundError as exc:
        if exc.name not in ("consph.run", "consph.run.cli"):
            raise
    return importlib.import_module("consph.cli")
"""

# Runs one CLI run in the child (argv after -c: the CLI's arguments).
LAUNCHER = PRELUDE + r"""
try:
    m = cli_module()
    sys.argv = ["consph"] + sys.argv[1:]
    try:
        takes_argv = bool(inspect.signature(m.main).parameters)
    except (TypeError, ValueError):
        takes_argv = True
    rc = m.main(sys.argv[1:]) if takes_argv else m.main()
finally:
    bad = outside_modules()
    if bad:
        print("bitcompare: consph modules loaded from outside " + TREE + ":\n  " + "\n  ".join(bad), file=sys.stderr)
        sys.stderr.flush()
        os._exit(3)
sys.exit(rc if rc is not None else 0)
"""

# Preflight: where consph and its CLI module resolve from, in the child's environment.
PROBE = PRELUDE + r"""
import consph
print(consph.__file__)
m = cli_module()
print(m.__name__, m.__file__)
bad = outside_modules()
if bad:
    print("consph modules loaded from outside " + TREE + ":\n  " + "\n  ".join(bad), file=sys.stderr)
    sys.exit(3)
"""


def git(*args, cwd=REPO, check=True):
    r = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f"git {' '.join(args)} failed: {r.stderr.strip()}")
    return r.stdout.strip()


def tail(text, n=25):
    lines = (text or "").rstrip().splitlines()
    return "\n".join(lines[-n:])


class Side:
    def __init__(self, label, root, commit, desc):
        self.label, self.root, self.commit, self.desc = label, Path(root), commit, desc
        self.broken = None          # reason the preflight failed, or None

    def env(self, threads):
        env = dict(os.environ)
        env["PYTHONPATH"] = str(self.root) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        env["NUMBA_NUM_THREADS"] = str(threads)
        env["PYTHONHASHSEED"] = "0"
        env["BITCOMPARE_TREE"] = str(self.root)
        env.pop("PYTHONSAFEPATH", None)
        return env


def preflight(side, threads):
    """Check, in a subprocess, that consph imports from side.root; sets side.broken otherwise."""
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=side.root, env=side.env(threads),
                       capture_output=True, text=True)
    if r.returncode != 0:
        side.broken = f"import check failed (rc {r.returncode}):\n{tail(r.stderr)}"
        print(f"[{side.label}] {side.desc}: IMPORT FAILED\n{indent(tail(r.stderr))}", flush=True)
        return
    lines = r.stdout.strip().splitlines()
    pkg = Path(lines[0]).resolve()
    cli = lines[1] if len(lines) > 1 else "?"
    print(f"[{side.label}] {side.desc}\n    consph from {pkg}\n    cli    {cli}", flush=True)
    if not pkg.is_relative_to(side.root.resolve()):
        side.broken = f"consph resolved to {pkg}, outside the tree {side.root}"
        print(f"[{side.label}] ERROR: {side.broken}", flush=True)


def indent(text, pad="    "):
    return "\n".join(pad + line for line in text.splitlines())


def run_one(side, case, scheme, extra, out, threads):
    """Run one CLI run; returns dict(ok, wall, error)."""
    if side.broken:
        return {"ok": False, "wall": 0.0, "error": side.broken}
    out.mkdir(parents=True, exist_ok=False)
    cmd = [sys.executable, "-c", LAUNCHER, "run", case, "--scheme", scheme, *extra, "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=side.root, env=side.env(threads), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    (out / "bitcompare.stdout").write_text(r.stdout)
    (out / "bitcompare.stderr").write_text(r.stderr)
    if r.returncode != 0:
        return {"ok": False, "wall": wall, "error": f"exit status {r.returncode}:\n{tail(r.stderr or r.stdout)}"}
    if not (out / "final.npz").is_file():
        return {"ok": False, "wall": wall, "error": f"no final.npz in {out}\n{tail(r.stderr or r.stdout)}"}
    return {"ok": True, "wall": wall, "error": None}


def load(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def compare(a, b):
    """(identical, keys, max_abs_diff or None, key where it is largest / first differing key, note)."""
    keys = sorted(set(a) | set(b))
    worst_key, worst, note = None, None, ""
    differ = [k for k in keys if k not in a or k not in b or a[k].dtype != b[k].dtype
              or a[k].shape != b[k].shape or a[k].tobytes() != b[k].tobytes()]
    for k in differ:
        if k not in a or k not in b:
            worst_key = worst_key or k
            note = note or f"{k} only on {'head' if k not in a else 'base'}"
            continue
        x, y = a[k], b[k]
        if x.shape != y.shape or x.dtype != y.dtype:
            note = note or f"{k}: {x.dtype}{x.shape} vs {y.dtype}{y.shape}"
        if x.shape == y.shape and np.issubdtype(x.dtype, np.number) and np.issubdtype(y.dtype, np.number):
            xf, yf = x.astype(np.float64), y.astype(np.float64)
            nan_mismatch = np.isnan(xf) != np.isnan(yf)
            d = np.abs(xf - yf)
            d = np.where(np.isnan(xf) & np.isnan(yf), 0.0, d)
            m = float("inf") if nan_mismatch.any() else float(np.max(d, initial=0.0))
            if m == 0.0:        # equal values, different bits: -0.0 vs 0.0, or NaN payloads
                note = note or f"{k}: equal values, different bits"
            if worst is None or m > worst:
                worst, worst_key = m, k
        else:
            worst_key = worst_key or k
    identical = not differ
    if differ:
        note = f"differ: {','.join(differ)}" + (f"; {note}" if note else "")
    return identical, keys, worst, worst_key, note


def digests(path):
    """sha256 of each array's raw bytes in an .npz, with dtype and shape."""
    out = {}
    for k, v in load(path).items():
        out[k] = {"sha256": hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest(),
                  "dtype": str(v.dtype), "shape": list(v.shape)}
    return out


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def versions():
    v = {"python": platform.python_version(), "executable": sys.executable}
    for pkg in ("numpy", "numba", "scipy", "llvmlite"):
        try:
            v[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            v[pkg] = None
    return v


def select_runs(spec):
    if not spec:
        return list(RUNS)
    wanted = [w for item in spec for w in item.split(",") if w.strip()]
    chosen = []
    for w in wanted:
        hits = [r for r in RUNS if w in (r[0], f"{r[0]}/{r[3]}")]
        if not hits:
            names = ", ".join(f"{c}/{lbl}" for c, _, _, lbl in RUNS)
            raise SystemExit(f"bitcompare: unknown run {w!r}; runs are: {names} (or a case name for both schemes)")
        chosen += [r for r in hits if r not in chosen]
    return [r for r in RUNS if r in chosen]      # keep the fixed order


def make_worktree(ref, path, made):
    commit = git("rev-parse", "--verify", f"{ref}^{{commit}}")
    git("worktree", "add", "--detach", str(path), commit)
    made.append(path)
    return commit


def remove_worktrees(made):
    for path in made:
        r = subprocess.run(["git", "worktree", "remove", "--force", str(path)], cwd=REPO,
                           capture_output=True, text=True)
        if r.returncode != 0:
            print(f"bitcompare: git worktree remove {path} failed: {r.stderr.strip()}; removing by hand",
                  file=sys.stderr)
            shutil.rmtree(path, ignore_errors=True)
            subprocess.run(["git", "worktree", "prune"], cwd=REPO, capture_output=True)


def _sigterm(signum, frame):
    raise SystemExit(128 + signum)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bitcompare", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="HEAD", metavar="REF", help="base commit (default HEAD)")
    ap.add_argument("--head", default=None, metavar="REF",
                    help="compare against a second worktree of REF instead of the working tree")
    ap.add_argument("--head-tree", default=None, metavar="PATH", help=argparse.SUPPRESS)  # testing: any tree
    ap.add_argument("--runs", nargs="+", default=None, metavar="RUN",
                    help="subset: CASE/LABEL (LABEL: the scheme, or spook) or CASE (every run of it); space- or comma-separated. "
                         "Runs: " + ", ".join(f"{c}/{lbl}" for c, _, _, lbl in RUNS))
    ap.add_argument("--keep", default=None, metavar="DIR",
                    help="write run outputs under DIR/{base,head}/CASE-SCHEME and keep them (DIR must be empty)")
    ap.add_argument("--threads", type=int, default=1, metavar="N", help="NUMBA_NUM_THREADS for both sides (default 1)")
    ap.add_argument("--digests", default=None, metavar="FILE",
                    help="write sha256 of every final.npz array per run and side, with versions, CPU and commits")
    ap.add_argument("--list", action="store_true", help="list the runs and exit")
    args = ap.parse_args(argv)

    if args.list:
        for c, s, extra, lbl in RUNS:
            print(f"{c}/{lbl:12s} --scheme {s} {' '.join(extra)}")
        return 0
    runs = select_runs(args.runs)
    if args.threads < 1:
        ap.error("--threads must be >= 1")
    if args.keep:
        keep = Path(args.keep).resolve()
        if keep.exists() and any(keep.iterdir()):
            ap.error(f"--keep {keep}: not empty (each run needs a fresh output directory)")
    signal.signal(signal.SIGTERM, _sigterm)

    t_start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="bitcompare-"))
    made = []
    try:
        try:
            base_commit = make_worktree(args.base, tmp / "base-tree", made)
            base = Side("base", tmp / "base-tree", base_commit, f"worktree of {args.base} ({base_commit[:10]})")
            if args.head is not None and args.head_tree is not None:
                ap.error("--head and --head-tree exclude each other")
            if args.head_tree is not None:
                ht = Path(args.head_tree).resolve()
                if not (ht / "consph").is_dir():
                    ap.error(f"--head-tree {ht}: no consph/ in it")
                head_commit = git("rev-parse", "HEAD", cwd=ht, check=False) or None
                head_dirty = None
                head = Side("head", ht, head_commit, f"tree {ht} (given by --head-tree)")
            elif args.head is not None:
                head_commit = make_worktree(args.head, tmp / "head-tree", made)
                head = Side("head", tmp / "head-tree", head_commit, f"worktree of {args.head} ({head_commit[:10]})")
                head_dirty = False
            else:
                head_commit = git("rev-parse", "HEAD")
                head_dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
                head = Side("head", REPO, head_commit,
                            f"working tree {REPO} (HEAD {head_commit[:10]}{', uncommitted changes' if head_dirty else ''})")
        except RuntimeError as exc:
            print(f"bitcompare: {exc}", file=sys.stderr)
            return 2
        outroot = keep if args.keep else tmp / "out"
        print(f"bitcompare: {len(runs)} runs, NUMBA_NUM_THREADS={args.threads}, python {sys.executable}")
        print(f"outputs under {outroot}{'' if args.keep else ' (removed at the end; --keep DIR to keep)'}", flush=True)
        for side in (base, head):
            preflight(side, args.threads)

        results = []
        for case, scheme, extra, lbl in runs:
            name = f"{case}/{lbl}"
            res = {"name": name}
            for side in (base, head):
                out = outroot / side.label / f"{case}-{lbl}"
                r = run_one(side, case, scheme, extra, out, args.threads)
                r["npz"] = out / "final.npz"
                res[side.label] = r
                status = "ok" if r["ok"] else "FAILED"
                print(f"  {name:26s} {side.label}: {status} ({r['wall']:.1f} s)", flush=True)
            if res["base"]["ok"] and res["head"]["ok"]:
                a, b = load(res["base"]["npz"]), load(res["head"]["npz"])
                res["identical"], res["keys"], res["maxdiff"], res["key"], res["note"] = compare(a, b)
            else:
                res["identical"], res["keys"], res["maxdiff"], res["key"], res["note"] = None, [], None, None, ""
            results.append(res)

        # table
        print()
        hdr = f"{'run':26s} {'keys':28s} {'identical':9s} {'max |diff|':>11s} {'at key':8s} {'base s':>7s} {'head s':>7s}"
        print(hdr)
        print("-" * len(hdr))
        for r in results:
            if r["identical"] is None:
                ident = "FAILED"
            else:
                ident = "yes" if r["identical"] else "NO"
            md = "" if r["maxdiff"] is None else ("0" if r["maxdiff"] == 0 else f"{r['maxdiff']:.3e}")
            if r["identical"] is False and r["maxdiff"] is None:
                md = "n/a"
            keys = ",".join(r["keys"]) if r["keys"] else "-"
            print(f"{r['name']:26s} {keys:28s} {ident:9s} {md:>11s} {(r['key'] or ''):8s} "
                  f"{r['base']['wall']:7.1f} {r['head']['wall']:7.1f}")
            if r["note"]:
                print(f"{'':26s} note: {r['note']}")
        failures = [(r["name"], lbl, r[lbl]["error"]) for r in results for lbl in ("base", "head") if not r[lbl]["ok"]]
        for name, lbl, err in failures:
            print(f"\n{name} [{lbl}] failed: {err.splitlines()[0] if err else ''}")
            rest = "\n".join(err.splitlines()[1:])
            if rest:
                print(indent(rest))

        if args.digests:
            doc = {"tool": "tools/bitcompare.py", "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                   "cpu": cpu_model(), "machine": platform.machine(), "platform": platform.platform(),
                   "numba_num_threads": args.threads, "versions": versions(),
                   "base": {"ref": args.base, "commit": base.commit},
                   "head": {"ref": args.head if args.head is not None else (args.head_tree or "working tree"), "commit": head.commit,
                            "uncommitted_changes": head_dirty},
                   "runs": {}}
            for (case, scheme, extra, _), r in zip(runs, results):
                entry = {"args": ["run", case, "--scheme", scheme, *extra], "identical": r["identical"]}
                for lbl in ("base", "head"):
                    entry[lbl] = digests(r[lbl]["npz"]) if r[lbl]["ok"] else {"failed": r[lbl]["error"]}
                doc["runs"][r["name"]] = entry
            Path(args.digests).write_text(json.dumps(doc, indent=1) + "\n")
            print(f"\ndigests written to {args.digests}")

        n_same = sum(1 for r in results if r["identical"])
        print(f"\n{n_same}/{len(results)} runs bit-identical; total {time.perf_counter() - t_start:.0f} s")
        return 0 if n_same == len(results) else 1
    finally:
        remove_worktrees(made)
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            shutil.rmtree(tmp / "base-tree", ignore_errors=True)
            shutil.rmtree(tmp / "head-tree", ignore_errors=True)
            try:
                tmp.rmdir()
            except OSError:
                pass


if __name__ == "__main__":
    sys.exit(main())
