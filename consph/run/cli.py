"""Command line (docs/conventions.md): ``consph cases``, ``consph run CASE ...``, ``consph restart DIR ...``,
``consph sweep CASE ...`` and ``consph stability CASE ...`` (consph.run.stability).

Thin: it parses, calls :func:`consph.run.simulate.run_case`, and maps errors to exit
statuses (2 bad input, 1 failed run, 0 otherwise).
"""
import argparse
import os
import sys

# determinism (issue 6): one BLAS thread unless the user chose otherwise, set before numpy loads; numba's own
# thread count (NUMBA_NUM_THREADS) is left alone: its loops gather, so results do not depend on it
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ.setdefault(_var, "1")

from consph.errors import ParameterError, RunFailed, RunInterrupted


def parse_value(text):
    """A --set value: a number, a word, or a bracketed list of them."""
    text = text.strip()
    if text.startswith("[") and text.endswith("]"):
        return [parse_value(t) for t in text[1:-1].split(",") if t.strip()]
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _number(v):
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return "not measured"


def set_syntax(value):
    """``value`` written as --set takes it back (parse_value): none, true / false, [a,b], or the value itself."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(set_syntax(v) for v in value) + "]"
    return str(value)


def parse_sets(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError("--set", item, "key=value")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v)
    return out


def _parser():
    from consph.run.docs import option_help
    from consph import __version__
    ap = argparse.ArgumentParser(prog="consph", description="SPH with constrained incompressibility "
                                 "(every option, parameter and output: docs/conventions.md)")
    ap.add_argument("--version", action="version", version=f"consph {__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("cases", help="list the cases")
    pa = sub.add_parser("params", help="list a case's --set parameters with their defaults, units and ranges")
    pa.add_argument("case", help=option_help("params").get("CASE"))
    h = option_help("run")
    r = sub.add_parser("run", help="run a case", description="Run a case; `consph params CASE` lists its --set names.")
    r.add_argument("case", help=h.get("CASE"))
    r.add_argument("--scheme", default=None, help=h.get("--scheme"))
    r.add_argument("--resolution", type=int, default=None, help=h.get("--resolution"))
    r.add_argument("--t-end", type=float, default=None, help=h.get("--t-end"))
    r.add_argument("--out", default=None, help=h.get("--out"))
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=h.get("--set"))
    r.add_argument("--checkpoint-every", type=int, default=0, metavar="K",
                   help=h.get("--checkpoint-every", "write a checkpoint into DIR/checkpoints every K steps (0: none)"))
    r.add_argument("--overwrite", action="store_true", help=h.get("--overwrite"))
    r.add_argument("--quiet", action="store_true", help=h.get("--quiet"))
    rs = sub.add_parser("restart", help="continue a run from its latest checkpoint")
    rs.add_argument("dir")
    rs.add_argument("--t-end", type=float, default=None)
    rs.add_argument("--out", default=None)
    rs.add_argument("--quiet", action="store_true")
    _stability_parser(sub)
    w = sub.add_parser("sweep", help="run a grid of runs and write sweep.csv and figures")
    w.add_argument("case")
    w.add_argument("--schemes", default=None, help="comma-separated scheme names; none: the case's default scheme")
    w.add_argument("--resolutions", required=True)
    w.add_argument("--t-end", type=float, default=None)
    w.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2")
    w.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    w.add_argument("--jobs", type=int, default=1)
    w.add_argument("--executor", default="local", help="local, dask:ADDRESS or mpi")
    w.add_argument("--out", default=None)
    for parser, cmd in ((rs, "restart"), (w, "sweep"), (sub.choices["stability"], "stability")):
        _document(parser, cmd)
    return ap


def _document(parser, cmd):
    """Each option of ``parser`` gets its meaning from docs/conventions.md's table 'consph CMD' as its help."""
    from consph.run.docs import option_help
    docs = option_help(cmd)
    for action in parser._actions:
        names = action.option_strings or [action.dest.upper()]
        text = next((docs[n] for n in sorted(names, key=len, reverse=True) if n in docs), None)
        if text is not None:
            action.help = text


def _params(case):
    """Print every --set name of ``case``: its default for that case, units, range and meaning (the last three
    from docs/conventions.md; the names and defaults from the case's parameter class)."""
    import dataclasses
    from consph.cases import get_case
    from consph.run.docs import parameter_rows
    c = get_case(case)
    p = c.Params()
    defaults = {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}
    docs = parameter_rows(c.name)
    width = max(len(n) for n in defaults) + 2
    for name in c.Params.set_names():
        units, rng, meaning = docs.get(name, ("", "", ""))
        print(f"{name:{width}s}{set_syntax(defaults[name]):14s} {units or '-':10s} {rng or '-':24s} {meaning}")
    if not docs:
        print("(units, ranges and meanings: docs/conventions.md, not found beside this installation)")
    return 0


def parse_sweeps(items):
    """--sweep key=v1,v2 -> {key: [v1, v2]} (a bracketed list stays one value)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError("--sweep", item, "key=v1,v2,...")
        k, v = item.split("=", 1)
        out[k.strip()] = [parse_value(t) for t in v.split(",") if t.strip()]
    return out


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        if args.cmd == "cases":
            from consph.cases import CASES
            width = max(len(name) for name in CASES) + 2
            for c in CASES.values():
                print(f"{c.name:{width}s}{c.description} [default scheme {c.default_scheme}]")
            return 0
        if args.cmd == "params":
            return _params(args.case)
        if args.cmd == "stability":
            return _stability(args)
        if args.cmd == "sweep":
            from consph.run.sweep import executor_from_spec, run_sweep
            if args.jobs < 1:
                raise ParameterError("--jobs", args.jobs, ">= 1")
            try:
                res = [int(r) for r in args.resolutions.split(",")]
            except ValueError:
                raise ParameterError("--resolutions", args.resolutions, "comma-separated integers") from None
            from consph.cases import get_case
            schemes = args.schemes.split(",") if args.schemes else [get_case(args.case).default_scheme]
            rows = run_sweep(args.case, schemes, res, sweeps=parse_sweeps(args.sweep),
                             fixed=parse_sets(args.set), t_end=args.t_end, out=args.out, jobs=args.jobs,
                             executor=executor_from_spec(args.executor, args.jobs))
            for r in rows:
                print(f"{r['scheme']:12s} N={r['resolution']:<5} {r['status']:7s} wall {float(r['wall_time_s']):8.2f} s  "
                      f"{r['headline_error']} = {_number(r['headline_value'])}")
            return 0
        if args.cmd == "restart":
            from consph.run.checkpoint import CheckpointError
            from consph.run.simulate import restart_case
            try:
                m = restart_case(args.dir, t_end=args.t_end, out=args.out, quiet=args.quiet)
            except CheckpointError as exc:
                print(f"consph: error: {exc}", file=sys.stderr)
                return 2
        else:
            from consph.run.simulate import run_case
            m = run_case(args.case, scheme=args.scheme, resolution=args.resolution, t_end=args.t_end,
                         out=args.out, overrides=parse_sets(args.set), quiet=args.quiet,
                         checkpoint_every=args.checkpoint_every, overwrite=args.overwrite)
        if not args.quiet:
            h = m["headline_error"]
            v = m["errors"].get(h)
            value = f"{v:.4g}" if v is not None else "not measured: " + m.get("not_measured", {}).get(h, "no value")
            print(f"{m['case']} {m['scheme']} N={m['resolution']}: {m['n_steps']} steps in {m['wall_time_s']:.1f} s, "
                  f"{h} = {value}")
        return 0
    except ParameterError as exc:
        print(f"consph: error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"consph: {exc}", file=sys.stderr)
        return 1
    except RunInterrupted as exc:
        print(f"consph: {exc}", file=sys.stderr)
        return 130


# --- consph stability CASE --scheme S (consph.run.stability) -------------------------------------
def _stability_parser(sub):
    st = sub.add_parser("stability", help="bisect the largest stable cfl (and, WCSPH, the smallest c0_factor)")
    st.add_argument("case")
    st.add_argument("--scheme", default=None)
    st.add_argument("--resolution", type=int, default=None)
    st.add_argument("--t-end", type=float, default=None)
    st.add_argument("--runs", type=int, default=7, help="runs per search (default 7)")
    st.add_argument("--cfl-range", default=None, metavar="LO,HI", help="default 0.05,1")
    st.add_argument("--c0-range", default=None, metavar="LO,HI", help="default 1,the case's c0_factor")
    st.add_argument("--no-c0", action="store_true", help="WCSPH: skip the c0_factor search")
    st.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    st.add_argument("--out", default=None, help="default results/stability/CASE-SCHEME/")
    st.add_argument("--quiet", action="store_true")


def _pair(name, text):
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(name, text, "two numbers LO,HI") from None
    return lo, hi


def _stability(args):
    """Exit status 0 with a map, 1 when no trial of the cfl search was stable."""
    from consph.run.stability import markdown, stability
    res = stability(args.case, scheme=args.scheme, resolution=args.resolution, t_end=args.t_end,
                    overrides=parse_sets(args.set), runs=args.runs, cfl_range=_pair("--cfl-range", args.cfl_range),
                    c0_range=_pair("--c0-range", args.c0_range), c0=not args.no_c0, out=args.out,
                    log=None if args.quiet else (lambda line: print(line, file=sys.stderr)))
    print(markdown([res]), end="")
    if res["cfl"]["stable"] is None:
        print(f"consph: no stable cfl in {res['cfl']['range']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
