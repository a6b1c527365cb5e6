"""Run-time checks and global measures: blow-up detection, energies, density error."""
import numpy as np
from numba import njit

from .errors import RunFailed

NAN, ESCAPED, DENSITY = 1, 2, 3
_REMEDY = {
    NAN: "reduce cfl or the forced dt; check the parameters (c0_factor, nu)",
    ESCAPED: "reduce cfl; add wall layers (one support width) or check wall velocities",
    DENSITY: "raise c0_factor (WCSPH) or tighten tol (constrained); reduce cfl",
}


@njit(cache=True)
def _scan(x, v, rho, nf, lo, hi, periodic, rho0, bound, one_sided):
    """(code, worst particle, value): first failed check among NaN, escape, density."""
    dim = x.shape[1]
    worst, wval = -1, 0.0
    for a in range(nf):
        for d in range(dim):
            if not (np.isfinite(x[a, d]) and np.isfinite(v[a, d])):
                return NAN, a, 0.0
        if not np.isfinite(rho[a]):
            return NAN, a, 0.0
    for a in range(nf):
        for d in range(dim):
            if not periodic[d] and (x[a, d] < lo[d] or x[a, d] > hi[d]):
                return ESCAPED, a, x[a, d]
    for a in range(nf):
        e = rho[a] / rho0 - 1.0
        e = max(e, 0.0) if one_sided else abs(e)
        if e > wval:
            worst, wval = a, e
    if wval > bound:
        return DENSITY, worst, wval
    return 0, worst, wval


def check_state(x, v, rho, nf, box, rho0, bound, step, t, one_sided=False):
    """Raise RunFailed naming step, time, worst particle and check; else return max |rho/rho0 - 1|.

    ``one_sided``: only compression counts (free surfaces, where a kernel deficit is no error).
    """
    code, a, val = _scan(x, v, rho, nf, box.lo, box.hi, box.periodic, rho0, bound, one_sided)
    if code == NAN:
        raise RunFailed("nan", step, t, a, f"non-finite state at x = {x[a].tolist()}", _REMEDY[NAN])
    if code == ESCAPED:
        raise RunFailed("escaped", step, t, a, f"particle left the domain at x = {x[a].tolist()}", _REMEDY[ESCAPED])
    if code == DENSITY:
        raise RunFailed("density", step, t, a, f"{'rho/rho0 - 1' if one_sided else '|rho/rho0 - 1|'} = {val:.3g} > bound {bound:g}", _REMEDY[DENSITY])
    return val


def kinetic_energy(v, m, nf):
    """sum_a m_a |v_a|^2 / 2 over fluid (J, per metre of depth in 2D)."""
    return 0.5 * float(np.sum(m[:nf] * np.einsum("ij,ij->i", v[:nf], v[:nf])))


def potential_energy(x, m, nf, g):
    """-sum_a m_a g . x_a over fluid (J); 0 without gravity."""
    if g is None:
        return 0.0
    return -float(np.sum(m[:nf] * (x[:nf] @ np.asarray(g, float))))


def momentum(v, m, nf):
    """Total fluid momentum (dim,) (kg m/s)."""
    return (m[:nf, None] * v[:nf]).sum(axis=0)
