"""numba's JIT time in this process so far (s): the compiler-lock sections (compilations and cache loads) that the
active consph.run.jit.CompileTimer measured.  A timed span subtracts the change over it to leave the JIT out
(issue 31, item 7: step 1's solve time held its compilation, 12.85 s against a 0.90 s stepping time)."""

_total = [0.0]


def seconds():
    """The JIT time measured so far (s); unchanged while no CompileTimer runs."""
    return _total[0]


def add(dt):
    _total[0] += dt


def now():
    """A clock (s) that stands still while numba compiles or loads from its cache (time.perf_counter less
    :func:`seconds`): the difference of two readings is a span's time without the JIT."""
    import time
    return time.perf_counter() - _total[0]
