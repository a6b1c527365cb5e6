"""How the pair loops are compiled: one set of numba options and the per-particle factors they share.

Every pair loop (RATES, the density gradient, wall extrapolation, shifting, the constrained scheme's
passes) is compiled with :data:`PAIR_LOOP`: ``error_model='numpy'`` (no zero-division checks, which
block the vectoriser) and ``fastmath`` with reassociation, contraction, reciprocals and no signed
zeros, so that a row's sum over its neighbours runs in vector lanes whose partial sums are combined in
a fixed order: deterministic, and the same for any thread count (a row is summed by one thread).  Not
``nnan``/``ninf``: the run checks test for NaN.  The bits then depend on the CPU's vector width
(metrics.json's provenance records the CPU target).
"""
from numba import njit, prange

PAIR_LOOP = dict(cache=True, parallel=True, error_model="numpy", fastmath={"reassoc", "contract", "arcp", "nsz"})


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
