"""Command line (conventions.md): ``consph cases`` and ``consph run CASE ...``.

Thin: it parses, calls :func:`consph.simulate.run_case`, and maps errors to exit
statuses (2 bad input, 1 failed run, 0 otherwise).
"""
import argparse
import sys

from .errors import ParameterError, RunFailed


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


def parse_sets(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError("--set", item, "key=value")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v)
    return out


def _parser():
    ap = argparse.ArgumentParser(prog="consph", description="SPH with constrained incompressibility")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("cases", help="list the cases")
    r = sub.add_parser("run", help="run a case")
    r.add_argument("case")
    r.add_argument("--scheme", default=None)
    r.add_argument("--resolution", type=int, default=None)
    r.add_argument("--t-end", type=float, default=None)
    r.add_argument("--out", default=None)
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    r.add_argument("--quiet", action="store_true")
    return ap


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        if args.cmd == "cases":
            from .cases import CASES
            for c in CASES.values():
                print(f"{c.name:18s} {c.description} [default scheme {c.default_scheme}]")
            return 0
        from .simulate import run_case
        m = run_case(args.case, scheme=args.scheme, resolution=args.resolution, t_end=args.t_end,
                     out=args.out, overrides=parse_sets(args.set), quiet=args.quiet)
        if not args.quiet:
            h = m["headline_error"]
            print(f"{m['case']} {m['scheme']} N={m['resolution']}: {m['n_steps']} steps in {m['wall_time_s']:.1f} s, "
                  f"{h} = {m['errors'].get(h, float('nan')):.4g}")
        return 0
    except ParameterError as exc:
        print(f"consph: error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"consph: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
