"""Read back the ParaView series a run writes (``vtk/particles.pvd`` + ``.vtu`` files): the package's reader
(consph.run.results), and the frames at given times."""
from consph.run.results import read_series as series, read_vtu as read  # noqa: F401


def at_times(pvd, times, tol=1e-9):
    """{t: arrays} for the requested times present in the series (relative tolerance ``tol``)."""
    got = {}
    for t, path in series(pvd):
        for want in times:
            if abs(t - want) <= tol * max(1.0, abs(want)):
                got[want] = read(path)
    return got
