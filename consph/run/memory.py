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
PRECHECK_MARGIN = 1.2  # the extrapolated estimate's margin (precheck)


def pairs_per_row(scene, skin):
    """Neighbour-list entries per row on a full lattice (the support ball of radius (1 + skin) support h)."""
    r = (1.0 + skin) * scene.support / scene.dx
    return (math.pi * r * r) if scene.dim == 2 else (4.0 / 3.0 * math.pi * r ** 3 if scene.dim == 3 else 2.0 * r)


def estimate(scheme_cls, scene, skin, n=None):
    """Estimated peak resident memory (B) of ``scheme_cls`` on ``scene`` with the Verlet ``skin`` (fraction), for
    ``n`` particles at the scene's spacing (None: the scene's own count)."""
    per_particle, per_pair = scheme_cls.MEMORY
    n = scene.particles.n if n is None else n
    return BASE + n * (per_particle + per_pair * pairs_per_row(scene, skin))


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


def precheck(build, scheme_cls, skin, resolution, probe=16, have=None):
    """Refuse (ParameterError naming the resolution) before the scene is placed: the particle count is extrapolated
    from the case's scenes at resolutions ``probe`` and 2 ``probe`` (``build(n)``) as a N^dim + b N^(dim - 1), the
    fluid's volume and the walls' layers; the scene's own check (:func:`check`) follows once it is built.  Returns
    the estimate (B), or None when ``resolution`` is within 4 probe (the build itself is small).  The extrapolation
    ran 0.5-12 % under the built scene's estimate (dam break N = 200 and 400, dam-break-3d N = 40), so a run is refused
    here when PRECHECK_MARGIN times it exceeds the memory available."""
    if resolution <= 4 * probe:
        return None
    s0, s1 = build(probe), build(2 * probe)
    d, n0, n1 = s0.dim, s0.particles.n, s1.particles.n
    # n0 = a p^d + b p^(d-1), n1 = a (2p)^d + b (2p)^(d-1)  =>  a = (n1 - 2^(d-1) n0) / (2^(d-1) p^d)
    a = max((n1 - 2 ** (d - 1) * n0) / (2 ** (d - 1) * probe ** d), 0.0)
    b = max((n0 - a * probe ** d) / probe ** (d - 1), 0.0)
    n = a * resolution ** d + b * resolution ** (d - 1)
    need = estimate(scheme_cls, s0, skin, n)
    have = available() if have is None else have
    if have is not None and PRECHECK_MARGIN * need > have:
        raise ParameterError("resolution", resolution,
                             f"a smaller one: about {n:.3g} particles (extrapolated from N = {probe}, {2 * probe}) need an estimated "
                             f"{need / 2 ** 30:.1f} GiB ({scheme_cls.name}; {PRECHECK_MARGIN * need / 2 ** 30:.1f} GiB "
                             f"with the extrapolation's margin), this machine has {have / 2 ** 30:.1f} GiB available")
    return need


def check(scheme_cls, scene, skin, resolution, have=None):
    """Refuse (ParameterError naming the resolution) a run whose estimate exceeds the available memory."""
    have = available() if have is None else have
    need = estimate(scheme_cls, scene, skin)
    if have is not None and need > have:
        raise ParameterError("resolution", resolution,
                             f"a smaller one: {scene.particles.n} particles need an estimated {need / 2 ** 30:.1f} "
                             f"GiB ({scheme_cls.name}), this machine has {have / 2 ** 30:.1f} GiB available")
    return need
