"""Velocity profiles of the channel runs at their output times, for the paper figures.

Reads each run's ParaView series (``runs/<scheme>_N<res>/vtk/particles.pvd``) at the
measurement times t = 0.02, 0.1, 1 s and writes ``profiles.csv`` beside ``sweep.csv``:
one line per fluid particle (scheme, resolution, t, y, vx).  The exact solutions
(Morris, Fox & Zhu 1997, Eqs. 21 and 22) are not stored: they live in ``consph.analysis.analytic``.
"""
import csv
import os

from consph.run.sweep import run_dir

try:
    from . import study, vtu
except ImportError:
    import study
    import vtu

TIMES = (0.02, 0.1, 1.0)
KEYS = ("L2_vx_rel_t0.02", "L2_vx_rel_t0.1", "L2_vx_rel_t1")      # the errors at TIMES
NOTE = "Cubic spline, h = 1.3 dx, Morris viscosity, c0 = 10 u_ref (WCSPH), tol = 1e-4 (constrained); to t = 1 s."


def main(case, argv):
    """The channel study of ``case`` ("poiseuille" or "couette"): validation/study.py with KEYS,
    and profiles.csv written by :func:`export`."""
    return study.main(case, argv, keys=KEYS, extra=export, note=NOTE)


def export(out, rows):
    path = os.path.join(out, "profiles.csv")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scheme", "resolution", "t", "y", "vx"])
        for r in rows:
            if r.get("status") != "ok":
                continue
            run = r.get("run_dir") or run_dir(out, {"scheme": r["scheme"], "resolution": int(r["resolution"])})
            pvd = os.path.join(run, "vtk", "particles.pvd")
            if not os.path.exists(pvd):
                continue
            for t, a in sorted(vtu.at_times(pvd, TIMES).items()):
                fluid = a["kind"] == 0
                for y, vx in zip(a["points"][fluid, 1], a["velocity"][fluid, 0]):
                    w.writerow([r["scheme"], r["resolution"], f"{t:g}", f"{y:.9e}", f"{vx:.9e}"])
    return path
