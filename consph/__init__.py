"""consph: Smoothed Particle Hydrodynamics with constrained incompressibility.

Two integrators share the kernels, neighbour search and scenes: the weakly
compressible predictor-corrector (:mod:`consph.schemes.wcsph`) and the constrained scheme
(:mod:`consph.schemes.constrained`, a family of formulations).  Start with :func:`consph.run.simulate.run_case` or the
``consph`` command line.
"""
import os as _os

__version__ = "0.1.0"

# numba's OpenMP workers (GNU libgomp, ACTIVE by default) spin after each parallel region and take the core
# from consph.sph.loops.over_rows' row blocks: two threads ran no faster than one (docs/decisions.md,
# "Vectorised pair loops"); set before numba starts its threads, a value of the user's own kept
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def load(directory: str):
    """A run's outputs read back (consph.run.results.Run): metrics, timeseries, steps, VTU frames, final state."""
    from consph.run.results import load as _load
    return _load(directory)
