"""Equation of state for the weakly compressible scheme.

Tait's equation in the form of Batchelor (1967) used by Monaghan (1994, Eq. 3.4)
and by the seed notes (CEHINAV-SPH):  p = rho0 c0^2 / gamma ((rho / rho0)^gamma - 1).

References
----------
- Batchelor, G.K. (1967), An Introduction to Fluid Dynamics, CUP.
- Monaghan, J.J. (1994), Simulating free surface flows with SPH, J. Comput. Phys.
  110, 399-406.
"""
from dataclasses import dataclass

import numpy as np
from numba import njit

from consph.errors import check_range


@dataclass(frozen=True)
class Tait:
    """Tait EOS parameters: rho0 (kg/m^3), c0 (m/s), gamma (-)."""
    rho0: float
    c0: float
    gamma: float = 7.0

    def __post_init__(self):
        check_range("rho0", self.rho0, 0.0, lo_open=True)
        check_range("c0", self.c0, 0.0, lo_open=True)
        check_range("gamma", self.gamma, 1.0)

    def as_array(self):
        """(rho0, c0, gamma) for jitted code."""
        return np.array([self.rho0, self.c0, self.gamma])


@njit(cache=True, inline="always")
def tait_pressure(rho, rho0, c0, gamma):
    """p(rho) in Pa (Monaghan 1994, Eq. 3.4)."""
    return rho0 * c0 * c0 / gamma * ((rho / rho0) ** gamma - 1.0)


@njit(cache=True, inline="always")
def tait_density(p, rho0, c0, gamma):
    """rho(p), the inverse of :func:`tait_pressure` (Adami et al. 2012, Eq. 28)."""
    base = 1.0 + gamma * p / (rho0 * c0 * c0)
    if base <= 0.0:
        base = 1e-12  # tension below -rho0 c0^2 / gamma: cavitation floor
    return rho0 * base ** (1.0 / gamma)


@njit(cache=True)
def pressure_from_density(rho, n, eos, p):
    """p[:n] = Tait(rho[:n]); ``eos`` = (rho0, c0, gamma)."""
    for a in range(n):
        p[a] = tait_pressure(rho[a], eos[0], eos[1], eos[2])


@njit(cache=True)
def density_from_pressure(p, n, eos, rho):
    """rho[:n] = Tait^-1(p[:n]); ``eos`` = (rho0, c0, gamma)."""
    for a in range(n):
        rho[a] = tait_density(p[a], eos[0], eos[1], eos[2])
