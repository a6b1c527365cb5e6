"""How the pair loops are compiled and run: one set of numba options, the row launcher, the per-particle factors.

Every pair loop (RATES, the density gradient, wall extrapolation, shifting, the constrained scheme's
passes) is a serial ``fn(lo, hi, ...)`` over rows lo .. hi-1 compiled with :data:`PAIR_LOOP`:
``error_model='numpy'`` (no zero-division checks, which block the vectoriser) and ``fastmath`` with
reassociation, contraction, reciprocals and no signed zeros, so that a row's sum over its neighbours runs
in vector lanes whose partial sums are combined in a fixed order.  Not ``nnan``/``ninf``: the run checks
test for NaN.  The bits then depend on the CPU's vector width (metrics.json's provenance records the CPU
target).

:func:`over_rows` runs such a loop on numba's thread count, one contiguous block of rows per thread, with
the GIL released (``nogil``): a row is summed by one thread in a fixed order, so any thread count gives the
same bits.  Not numba's ``prange``: a parallel function's loop body is compiled twice, once alone and once
linked into the function, and with reassociation the two copies vectorise differently; the first process
runs the first copy, a process that loads the cache the second, so the bits of a run depended on whether
numba's cache was warm (docs/decisions.md, "Vectorised pair loops").
"""
from concurrent.futures import ThreadPoolExecutor

import numba
from numba import njit, prange

PAIR_LOOP = dict(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract", "arcp", "nsz"})

_POOL = []          # one ThreadPoolExecutor, made at the first call with more than one thread


def over_rows(fn, lo, hi, *args):
    """Calls ``fn(a, b, *args)`` for contiguous blocks [a, b) covering rows lo .. hi-1, one block per thread of
    ``numba.get_num_threads()`` (the calling thread takes the first); returns when every block is done."""
    t = numba.get_num_threads()
    if t == 1 or hi - lo < 2 * t:
        fn(lo, hi, *args)
        return
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(max_workers=numba.config.NUMBA_NUM_THREADS - 1,
                                        thread_name_prefix="consph-rows"))
    cut = [lo + ((hi - lo) * i) // t for i in range(t + 1)]
    jobs = [_POOL[0].submit(fn, cut[i], cut[i + 1], *args) for i in range(1, t)]
    try:
        fn(cut[0], cut[1], *args)
    finally:
        for job in jobs:
            job.result()


@njit(cache=True, parallel=True, error_model="numpy")
def particle_factors(n, rho, m, p, irho, vol, pr2):
    """Per particle, once per evaluation, for rows 0 .. n-1: 1/rho (m^3/kg) into ``irho``, the volume V = m/rho
    (m^dim) into ``vol`` and p/rho^2 (Pa m^6/kg^2) into ``pr2`` (skipped when ``p`` is None), so a pair loop
    multiplies where it would divide."""
    for b in prange(n):
        ir = 1.0 / rho[b]
        irho[b] = ir
        vol[b] = m[b] * ir
        if p is not None:
            pr2[b] = p[b] * ir * ir
