"""The memory a run will need, estimated before anything large is allocated, and the refusal of a run that
cannot fit (issue 16, item 6).

estimate = BASE + N (B_particle + B_pair n_pairs), n_pairs = the neighbour-list entries per row: the
particles of a lattice of spacing dx within the list radius (1 + skin) support h, a disc or ball.
The per-particle and per-pair bytes are each scheme's (``Scheme.MEMORY``), measured on the dam break
at 1e6 particles (benchmarks/README.md, 'A million particles'): WCSPH 760 MB peak (22 int32 entries
per row), the constrained scheme 2.0 GB (lists with pair vectors and distances, and pair gradients).
"""
import math
import os

from consph.errors import ParameterError

BASE = 250e6          # the interpreter, numpy, numba and LLVM (B)


def pairs_per_row(scene, skin):
    """Neighbour-list entries per row on a full lattice (the support ball of radius (1 + skin) support h)."""
    r = (1.0 + skin) * scene.support / scene.dx
    return (math.pi * r * r) if scene.dim == 2 else (4.0 / 3.0 * math.pi * r ** 3 if scene.dim == 3 else 2.0 * r)


def estimate(scheme_cls, scene, skin):
    """Estimated peak resident memory (B) of ``scheme_cls`` on ``scene`` with the Verlet ``skin`` (fraction)."""
    per_particle, per_pair = scheme_cls.MEMORY
    return BASE + scene.particles.n * (per_particle + per_pair * pairs_per_row(scene, skin))


def available():
    """Memory the machine can give (B): MemAvailable of /proc/meminfo, else the physical memory; None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check(scheme_cls, scene, skin, resolution, have=None):
    """Refuse (ParameterError naming the resolution) a run whose estimate exceeds the available memory."""
    have = available() if have is None else have
    need = estimate(scheme_cls, scene, skin)
    if have is not None and need > have:
        raise ParameterError("resolution", resolution,
                             f"a smaller one: {scene.particles.n} particles need an estimated {need / 2 ** 30:.1f} "
                             f"GiB ({scheme_cls.name}), this machine has {have / 2 ** 30:.1f} GiB available")
    return need
