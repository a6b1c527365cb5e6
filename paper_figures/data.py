"""Readers of ``validation/results`` (never a simulation): sweeps, summaries, runs, reference data."""
import csv
import json
import os

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
DEFAULT_RESULTS = os.path.join(ROOT, "validation", "results")
REFERENCE = os.path.join(ROOT, "consph", "cases", "data")


class Missing(Exception):
    """An input of a figure is not there; the figure is skipped with this message."""


def _need(path):
    if not os.path.exists(path):
        raise Missing(f"{os.path.relpath(path)} not found")
    return path


def sweep(results, case):
    """Rows of ``<case>/sweep.csv`` that finished, numbers as floats where they parse."""
    rows = []
    with open(_need(os.path.join(results, case, "sweep.csv"))) as fh:
        for r in csv.DictReader(fh):
            if r.get("status") != "ok":
                continue
            rows.append({k: _num(v) for k, v in r.items()})
    if not rows:
        raise Missing(f"{case}/sweep.csv holds no finished run")
    return rows


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return v


def summary(results, case):
    return json.load(open(_need(os.path.join(results, case, "summary.json"))))


def profiles(results, case):
    """{(scheme, resolution, t): (y, vx)} from ``<case>/profiles.csv``."""
    out = {}
    with open(_need(os.path.join(results, case, "profiles.csv"))) as fh:
        for r in csv.DictReader(fh):
            out.setdefault((r["scheme"], int(r["resolution"]), float(r["t"])), []).append((float(r["y"]), float(r["vx"])))
    return {k: tuple(np.array(c) for c in zip(*sorted(v))) for k, v in out.items()}


def run_path(results, case, scheme, resolution, name):
    return _need(os.path.join(results, case, "runs", f"{scheme}_N{int(resolution)}", name))


def timeseries(results, case, scheme, resolution):
    """Columns of a run's ``timeseries.csv`` as arrays."""
    with open(run_path(results, case, scheme, resolution, "timeseries.csv")) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def reference(name):
    """(citation line, T, value) of a reference CSV in consph/cases/data (the package data)."""
    path = _need(os.path.join(REFERENCE, name + ".csv"))
    with open(path) as fh:
        cite = fh.readline().lstrip("# ").strip()
    a = np.loadtxt(path, delimiter=",", skiprows=2)
    return cite, a[:, 0], a[:, 1]
