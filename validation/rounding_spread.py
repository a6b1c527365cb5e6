"""Does a change that moves bits on purpose stay inside the spread of rounding?  A case is run at a base
commit unperturbed and with its initial positions perturbed by ``--eps`` dx (Gaussian, one run per seed), and
in this tree unperturbed (and with ``--head-seeds``, perturbed too); each of the case's error measures
(metrics.json ``errors``) is printed with the base runs' spread [min, median, max] and how many of this tree's
runs lie inside it, beside the fraction expected of runs drawn from one distribution.  For the laminar channels
(Poiseuille, Couette), whose errors do not depend on rounding, the check is instead that this tree's errors
equal the base's to ``--digits`` significant digits.

Each run is its own process with the tree on PYTHONPATH (the launcher of tools/bitcompare.py), one numba
thread, runs of the two trees alternating.

    python validation/rounding_spread.py --case dam-break --resolution 40 --base REF [--seeds 1,2,3]
        [--head-seeds 1,2,3] [--eps 1e-12]
    python validation/rounding_spread.py --case poiseuille --base REF --seeds ''
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))
import bitcompare as bc  # noqa: E402

CHILD = bc.PRELUDE + r"""
import json
import numpy as np
from consph.run.simulate import run_case
from consph.cases import CASES
case, resolution, t_end, seed, eps, out, scheme = sys.argv[1:8]
cls = type(CASES[case])
if int(seed) >= 0:
    make = cls.scene
    def scene(self, params, res):
        s = make(self, params, res)
        nf = s.particles.n_fluid
        rng = np.random.default_rng(int(seed))
        s.particles.x[:nf] += float(eps) * s.dx * rng.standard_normal(s.particles.x[:nf].shape)
        return s
    cls.scene = scene
m = run_case(case, scheme=None if scheme == "-" else scheme, resolution=int(resolution) if resolution != "-" else None,
             t_end=float(t_end) if t_end != "-" else None, out=out, quiet=True)
assert not outside_modules(), outside_modules()
print("RESULT " + json.dumps({"status": m.get("status"), "errors": m.get("errors"), "steps": m.get("n_steps"),
                              "wall": m.get("wall_time_s")}))
"""


def one(root, case, resolution, t_end, seed, eps, out, scheme="-"):
    env = dict(os.environ, PYTHONPATH=str(root), BITCOMPARE_TREE=str(root), NUMBA_NUM_THREADS="1",
               PYTHONHASHSEED="0")
    env.pop("PYTHONSAFEPATH", None)
    cmd = [sys.executable, "-c", CHILD, case, str(resolution), str(t_end), str(seed), str(eps), str(out), scheme]
    p = subprocess.run(cmd, cwd=str(root), env=env, capture_output=True, text=True)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    if p.returncode != 0 or not lines:
        raise SystemExit(f"run failed in {root} (seed {seed}):\n{p.stderr[-3000:]}")
    return json.loads(lines[-1][7:])


def flat(errors, prefix=""):
    """The numeric leaves of metrics.json's ``errors``, by dotted key."""
    out = {}
    for k, v in (errors or {}).items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = float(v)
    return out


def same_digits(a, b, digits):
    if a == b or (math.isnan(a) and math.isnan(b)):
        return True
    return abs(a - b) <= 0.5 * 10 ** (1 - digits) * max(abs(a), abs(b))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", required=True)
    ap.add_argument("--scheme", default="-", help="the scheme ('-': the case's default)")
    ap.add_argument("--resolution", default="-")
    ap.add_argument("--t-end", default="-")
    ap.add_argument("--base", required=True, help="the commit before the change (a git worktree)")
    ap.add_argument("--seeds", default="1,2,3", help="perturbed base runs ('' for none)")
    ap.add_argument("--head-seeds", default="", help="perturbed runs of this tree too ('' for none)")
    ap.add_argument("--eps", type=float, default=1e-12, help="the perturbation, in dx")
    ap.add_argument("--digits", type=int, default=4)
    ap.add_argument("--out", default=None, help="a markdown table is written here too")
    a = ap.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
    head_seeds = [int(s) for s in a.head_seeds.split(",") if s.strip()]
    tmp = Path(tempfile.mkdtemp(prefix="spread-"))
    made = []
    try:
        base = tmp / "base"
        bc.make_worktree(a.base, base, made)
        runs = [("base", base, -1), ("head", REPO, -1)]
        for k in range(max(len(seeds), len(head_seeds))):        # the two trees alternating
            runs += [(f"base, seed {seeds[k]}", base, seeds[k])] if k < len(seeds) else []
            runs += [(f"head, seed {head_seeds[k]}", REPO, head_seeds[k])] if k < len(head_seeds) else []
        res = {}
        for label, root, seed in runs:
            r = one(root, a.case, a.resolution, a.t_end, seed, a.eps, tmp / label.replace(", ", "-").replace(" ", ""),
                    a.scheme)
            res[label] = r
            print(f"{label}: {r['status']}, {r['steps']} steps, {r['wall']:.1f} s", flush=True)
        keys = sorted(set().union(*(flat(r["errors"]).keys() for r in res.values())))
        base_labels = [lab for lab, _, _ in runs if lab.startswith("base")]
        head_labels = [lab for lab, _, _ in runs if lab.startswith("head")]
        nb = len(base_labels)
        lines = [f"`python validation/rounding_spread.py --case {a.case} --scheme {a.scheme} "
                 f"--resolution {a.resolution} --t-end {a.t_end} --base {a.base} --seeds '{a.seeds}' "
                 f"--head-seeds '{a.head_seeds}' --eps {a.eps}`", ""]
        if seeds:
            lines += [f"{nb} base runs (unperturbed and {len(seeds)} seeds), {len(head_labels)} runs of this tree. "
                      f"A run of the same distribution falls inside the range of {nb} runs with probability "
                      f"(n - 1) / (n + 1) = {(nb - 1) / (nb + 1):.2f}.", "",
                      "| measure | base min | base median | base max | this tree | inside (or equal to "
                      f"{a.digits} digits) |",
                      "|---|---|---|---|---|---|"]
        else:
            lines += ["| measure | base | this tree | verdict |", "|---|---|---|---|"]
        inside_total = 0
        for k in keys:
            bv = [flat(res[lab]["errors"]).get(k, float("nan")) for lab in base_labels]
            bv = [v for v in bv if not math.isnan(v)]
            hv = [flat(res[lab]["errors"]).get(k, float("nan")) for lab in head_labels]
            if seeds and bv:
                lo, hi = min(bv), max(bv)
                # inside the range, or equal to --digits digits to one of the base runs (a range of width 0)
                n_in = sum(lo <= h <= hi or any(same_digits(h, v, a.digits) for v in bv) for h in hv)
                inside_total += n_in
                med = statistics.median(bv)
                lines.append(f"| {k} | {lo:.4g} | {med:.4g} | {hi:.4g} | " + ", ".join(f"{h:.4g}" for h in hv)
                             + f" | {n_in}/{len(hv)} |")
            else:
                h, b0 = hv[0], flat(res["base"]["errors"]).get(k, float("nan"))
                verdict = "equal" if same_digits(h, b0, a.digits) else f"differs at {a.digits} digits"
                lines.append(f"| {k} | {b0:.6g} | {h:.6g} | {verdict} |")
        if seeds:
            n_all = len(keys) * len(head_labels)
            lines += ["", f"Inside: {inside_total} of {n_all} ({inside_total / max(n_all, 1):.2f}; expected "
                      f"{(nb - 1) / (nb + 1):.2f} for runs of one distribution)."]
        text = "\n".join(lines)
        print(text)
        if a.out:
            Path(a.out).parent.mkdir(parents=True, exist_ok=True)
            Path(a.out).write_text(text + "\n")
    finally:
        bc.remove_worktrees(made)


if __name__ == "__main__":
    main()
