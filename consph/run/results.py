"""Read a run's directory back (issue 31, item 12): ``consph.load(DIR)``.

    run = consph.load("results/dam-break")
    run.metrics["errors"]                       # metrics.json, a dict
    run.timeseries["Z"]                         # timeseries.csv as a numpy record array (None without one)
    run.steps                                   # steps.csv likewise (the constrained scheme's per-step record)
    run.frames                                  # [(t, path)] of the VTU series, in time order
    run.frame(-1)["p"]                          # one frame's arrays: 'points' (n, 3) and the point data by name
    run.state["x"]                              # final.npz (or failed_state.npz / interrupted_state.npz)

The VTU reader knows the layout consph writes (:func:`consph.run.io.write_points_vtu`: raw appended data, each
array a UInt64 byte count and its values)."""
import csv
import json
import os
import re
import xml.etree.ElementTree as ET

import numpy as np

_TYPES = {"Float64": "<f8", "Float32": "<f4", "Int32": "<i4", "Int64": "<i8", "UInt8": "u1", "UInt64": "<u8"}
STATES = ("final.npz", "failed_state.npz", "interrupted_state.npz")


def read_series(pvd):
    """[(t, path)] of a ``.pvd`` collection, in time order."""
    root = ET.parse(pvd).getroot()
    base = os.path.dirname(pvd)
    return sorted((float(d.get("timestep")), os.path.join(base, d.get("file"))) for d in root.iter("DataSet"))


def read_vtu(path):
    """Arrays of one ``.vtu`` consph wrote: 'points' (n, 3) and the point data by name."""
    raw = open(path, "rb").read()
    start = raw.index(b"<AppendedData")
    data = raw.index(b"_", raw.index(b">", start)) + 1
    head = raw[:start].decode("ascii", "replace")
    out = {}
    for tag in re.finditer(r"<DataArray ([^>]*)/>", head):
        attrs = dict(re.findall(r'(\w+)="([^"]*)"', tag.group(1)))
        if attrs.get("format") != "appended":
            continue
        o = data + int(attrs["offset"])
        nbytes = int(np.frombuffer(raw, "<u8", 1, o)[0])
        dtype = np.dtype(_TYPES[attrs["type"]])
        a = np.frombuffer(raw, dtype, nbytes // dtype.itemsize, o + 8)
        k = int(attrs.get("NumberOfComponents", 1))
        out[attrs["Name"]] = a.reshape(-1, k) if k > 1 else a
    return out


def read_csv(path):
    """A CSV of numbers (with a header) as a numpy record array, one field per column; None if absent or empty."""
    if not os.path.exists(path):
        return None
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if len(rows) < 2:
        return None
    names, body = rows[0], rows[1:]

    def num(v):
        try:
            return float(v)
        except ValueError:
            return np.nan
    cols = [np.array([num(r[i]) if i < len(r) else np.nan for r in body]) for i in range(len(names))]
    return np.rec.fromarrays(cols, names=[re.sub(r"\W", "_", n) if not n.isidentifier() else n for n in names])


class Run:
    """A run's outputs; see the module docstring."""

    def __init__(self, directory):
        self.dir = directory
        path = os.path.join(directory, "metrics.json")
        if not os.path.exists(path):
            from consph.errors import ParameterError
            raise ParameterError("directory", directory, "a run's directory (metrics.json not found)")
        with open(path) as fh:
            self.metrics = json.load(fh)
        self.timeseries = read_csv(os.path.join(directory, "timeseries.csv"))
        self.steps = read_csv(os.path.join(directory, "steps.csv"))
        pvd = os.path.join(directory, "vtk", "particles.pvd")
        self.frames = read_series(pvd) if os.path.exists(pvd) else []

    def frame(self, k):
        """The arrays of frame ``k`` of :attr:`frames` (negative counts from the end)."""
        return read_vtu(self.frames[k][1])

    @property
    def state(self):
        """The last particle state written (final, failed or interrupted), its arrays by name; None if none."""
        for name in STATES:
            path = os.path.join(self.dir, name)
            if os.path.exists(path):
                with np.load(path) as d:
                    return {k: d[k] for k in d.files}
        return None

    def __repr__(self):
        m = self.metrics
        return f"Run({self.dir!r}: {m.get('case')} {m.get('scheme')} N={m.get('resolution')}, {m.get('status')})"


def load(directory: str) -> Run:
    """The outputs of the run in ``directory`` (a :class:`Run`)."""
    return Run(directory)
