"""Jitted update kernels shared by the predictor-corrector schemes (in place, no allocation).

These loops are serial: they are memory-bound and a few microseconds per thousand
particles, less than a parallel launch costs on a loaded machine.

The predictor carries the seed's slip corrected: r^{n+1} = r^n + dt v^n + dt^2/2 f^n
(the notes print dt/2 f^n, which is not a length); tests/schemes/test_wcsph.py checks a
free fall is exact and the temporal order is 2.
"""
import numpy as np
from numba import njit


@njit(cache=True)
def predict(nf, dt, x, v, f, rho, drho, kind, lo, length, periodic):
    """Seed step 1 for fluid rows; moving walls advance with their prescribed velocity.

    r <- r + dt v + dt^2/2 f;  v <- v + dt f;  rho <- rho + dt drho (if drho is not None).
    """
    n, dim = x.shape
    for a in range(n):
        if a < nf:
            for d in range(dim):
                x[a, d] += dt * v[a, d] + 0.5 * dt * dt * f[a, d]
                v[a, d] += dt * f[a, d]
            if drho is not None:
                rho[a] += dt * drho[a]
        elif kind[a] == 2:
            for d in range(dim):
                x[a, d] += dt * v[a, d]
        for d in range(dim):
            if periodic[d]:
                x[a, d] = lo[d] + (x[a, d] - lo[d]) % length[d]


@njit(cache=True)
def correct(nf, dt, v, f_old, f_new, rho, drho_old, drho_new):
    """Seed step 4: v <- v + dt/2 (f^{n+1/2} - f^n); rho likewise; then f^n <- f^{n+1/2}."""
    dim = v.shape[1]
    for a in range(nf):
        for d in range(dim):
            v[a, d] += 0.5 * dt * (f_new[a, d] - f_old[a, d])
            f_old[a, d] = f_new[a, d]
        if drho_old is not None:
            rho[a] += 0.5 * dt * (drho_new[a] - drho_old[a])
            drho_old[a] = drho_new[a]


@njit(cache=True)
def max_norm(a, n):
    """max_i |a_i| over rows 0 .. n-1 of an (N, dim) array."""
    m = 0.0
    for i in range(n):
        s = 0.0
        for d in range(a.shape[1]):
            s += a[i, d] * a[i, d]
        m = max(m, s)
    return np.sqrt(m)


@njit(cache=True)
def advance(nf, dt, x, v, kind, lo, length, periodic):
    """Symplectic Euler's position update r <- r + dt v for fluid rows and moving walls; wrap periodic axes."""
    n, dim = x.shape
    for a in range(n):
        if a < nf or kind[a] == 2:
            for d in range(dim):
                x[a, d] += dt * v[a, d]
        for d in range(dim):
            if periodic[d]:
                x[a, d] = lo[d] + (x[a, d] - lo[d]) % length[d]
