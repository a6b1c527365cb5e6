"""Outputs of a run: metrics.json, final.npz, a VTU series with its .pvd, provenance."""
import json
import os
import platform
import subprocess
import sys

import numpy as np


def provenance():
    """Versions, git commit (when known) and thread count of this process."""
    import numba
    import scipy
    from consph import __version__
    try:
        import osqp
        osqp_v = getattr(osqp, "__version__", "unknown")
    except ImportError:
        osqp_v = None
    commit = None
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        commit = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"consph": __version__, "git_commit": commit, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__, "osqp": osqp_v,
            "threads": numba.get_num_threads(), "platform": platform.platform(), "argv": sys.argv}


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, float) and not np.isfinite(o):
        return str(o)
    return o


def write_json(path, data):
    """Atomic JSON write (temporary file, then rename)."""
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(_jsonable(data), fh, indent=2)
    os.replace(tmp, path)


def write_state(path, sim):
    """x, v, rho, p, m, kind, t of an integrator as .npz (atomic), rows in the scene's particle order."""
    tmp = path + ".tmp.npz"
    o = sim.original_order
    np.savez(tmp, x=o(sim.x), v=o(sim.v), rho=o(sim.rho), p=o(sim.pressure()), m=o(sim.m), kind=o(sim.kind), t=sim.t)
    os.replace(tmp, path)


def write_series(path, rows):
    """Rows (list of dicts with equal keys) as CSV with a header; nothing for no rows."""
    if not rows:
        return
    keys = list(rows[0])
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join(f"{r[k]:.9g}" for k in keys) + "\n")
    os.replace(tmp, path)


class VtkSeries:
    """Particle snapshots as .vtu files (pyevtk) listed in a .pvd collection.

    The .pvd is rewritten after every snapshot, so a run that stops keeps a valid series.
    """

    def __init__(self, directory, name="particles"):
        self.dir = directory
        self.name = name
        os.makedirs(directory, exist_ok=True)
        self.files = []

    def write(self, sim):
        from pyevtk.hl import pointsToVTK
        from pyevtk.vtk import VtkGroup
        k = len(self.files)
        base = os.path.join(self.dir, f"{self.name}_{k:05d}")
        o = sim.original_order                     # rows in the scene's particle order
        x = np.zeros((sim.x.shape[0], 3))
        x[:, :sim.x.shape[1]] = o(sim.x)
        v = np.zeros_like(x)
        v[:, :sim.v.shape[1]] = o(sim.v)
        c = [np.ascontiguousarray(x[:, d]) for d in range(3)]
        data = {"velocity": tuple(np.ascontiguousarray(v[:, d]) for d in range(3)),
                "rho": o(sim.rho), "p": o(sim.pressure()), "kind": o(sim.kind).astype(np.int32)}
        path = pointsToVTK(base, *c, data=data)
        self.files.append((path, sim.t))
        group = VtkGroup(os.path.join(self.dir, self.name))
        for f, t in self.files:
            group.addFile(filepath=f, sim_time=t)
        group.save()
