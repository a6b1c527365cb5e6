"""The user's reference, docs/conventions.md, read at run time for ``consph run --help`` and
``consph params CASE`` (so the help and the document cannot differ).

The document lies beside the package in a source checkout or an editable install (the README's);
where it is absent (a wheel), :func:`tables` returns {} and the help falls back to the option names.
"""
import os
import re

_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "docs",
                     "conventions.md")


def tables(path=_PATH):
    """{heading: [row dicts]} of the first table under each ``#``-heading of the document; {} when absent.
    A row dict maps the table's column names to the cells, backquotes removed."""
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except OSError:
        return {}
    out, heading, header = {}, None, None
    for line in lines:
        m = re.match(r"^#+\s+(.*\S)\s*$", line)
        if m:
            heading, header = m.group(1), None
            continue
        if not line.startswith("|"):
            header = None                            # a table ends at its first other line
            continue
        if heading is None:
            continue
        cells = [c.strip().replace("`", "") for c in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            if heading in out:
                heading = None                       # only the first table under a heading
            else:
                out[heading] = []
        elif not all(set(c) <= set("-: ") for c in cells):
            out[heading].append(dict(zip(header, cells)))
    return out


def option_help(cmd, docs=None):
    """{option: "VALUE; MEANING"} of the table under 'consph CMD' (argparse help strings: % escaped)."""
    docs = tables() if docs is None else docs
    return {r.get("option", ""): f"{r.get('value', '')}; {r.get('meaning', '')}".replace("%", "%%")
            for r in docs.get(f"consph {cmd}", [])}


def parameter_rows(case, docs=None):
    """{--set name: (units, range, meaning)} for ``case``: the common and solver tables, then the case's own
    table (its rows override: a case changes a common default or range)."""
    docs = tables() if docs is None else docs
    rows = {}
    own = [h for h in docs if h.startswith("Case parameters:") and
           case in [n.strip() for n in h.split(":", 1)[1].split(",")]]
    for heading in ["Common parameters", "Constrained-scheme parameters"] + own:
        for r in docs.get(heading, []):
            rows[r.get("name", "")] = (r.get("units", ""), r.get("range", ""), r.get("meaning", ""))
    return rows
