"""consph: Smoothed Particle Hydrodynamics with constrained incompressibility.

Two integrators share the kernels, neighbour search and scenes: the weakly
compressible predictor-corrector (:mod:`consph.schemes.wcsph`) and the constrained scheme
(:mod:`consph.schemes.constrained`, a family of formulations).  Start with :func:`consph.run.simulate.run_case` or the
``consph`` command line.
"""
__version__ = "0.1.0"
