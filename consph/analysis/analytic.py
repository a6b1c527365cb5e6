"""Analytic solutions, written once; tests, validation and figures import them.

References
----------
- Morris, J.P., Fox, P.J. & Zhu, Y. (1997), Modeling low Reynolds number
  incompressible flows using SPH, J. Comput. Phys. 136, 214-226, Eqs. 21-22
  (transient plane Poiseuille and Couette flow, series solutions).
- Taylor, G.I. & Green, A.E. (1937), Mechanism of the production of small eddies
  from large ones, Proc. R. Soc. Lond. A 158, 499-521.
- Adami, S., Hu, X.Y. & Adams, N.A. (2012), A generalized wall boundary condition for
  smoothed particle hydrodynamics, J. Comput. Phys. 231, 7057-7075, Sec. 4.1
  (hydrostatic water column).
"""
import numpy as np


def poiseuille(y, t, F, L, nu, n_terms=200):
    """v_x(y, t) (m/s) between plates at y = 0 and y = L, started from rest.

    Body force F (m/s^2) along x.  Morris et al. (1997), Eq. 21:
    v_x = F/(2 nu) y (L - y) - sum_n 4 F L^2 / (nu pi^3 (2n+1)^3) sin(pi y (2n+1) / L)
          exp(-(2n+1)^2 pi^2 nu t / L^2).
    """
    y = np.asarray(y, dtype=np.float64)
    k = 2 * np.arange(n_terms)[:, None] + 1.0
    series = (4 * F * L ** 2 / (nu * np.pi ** 3 * k ** 3) * np.sin(np.pi * y.ravel() * k / L)
              * np.exp(-(k ** 2) * np.pi ** 2 * nu * t / L ** 2)).sum(axis=0)
    return (F / (2 * nu) * y.ravel() * (L - y.ravel()) - series).reshape(y.shape)


def couette(y, t, V0, L, nu, n_terms=400):
    """v_x(y, t) (m/s) with the plate at y = L moving at V0 from t = 0, y = 0 at rest.

    Morris et al. (1997), Eq. 22:
    v_x = V0 y / L + sum_n 2 V0 / (n pi) (-1)^n sin(n pi y / L) exp(-nu n^2 pi^2 t / L^2).
    """
    y = np.asarray(y, dtype=np.float64)
    n = np.arange(1, n_terms + 1)[:, None].astype(np.float64)
    series = (2 * V0 / (n * np.pi) * (-1.0) ** n * np.sin(n * np.pi * y.ravel() / L)
              * np.exp(-nu * n ** 2 * np.pi ** 2 * t / L ** 2)).sum(axis=0)
    return (V0 * y.ravel() / L + series).reshape(y.shape)


def taylor_green_decay_rate(Re):
    """Decay rate b (1/s) of the velocity amplitude, u_max = U exp(-b t), b = 8 pi^2 / Re (L = 1)."""
    return 8 * np.pi ** 2 / Re      # 2 nu k^2 with nu = U L / Re, k = 2 pi / L, U = L = 1


def taylor_green_mode(x):
    """Unit-amplitude velocity shape (n, 2) of the Taylor-Green vortex on the unit square.

    e(x, y) = (-cos(2 pi x) sin(2 pi y), sin(2 pi x) cos(2 pi y)); the velocity is
    U exp(-b t) e (Taylor & Green 1937).
    """
    x = np.asarray(x, dtype=np.float64)
    k = 2 * np.pi
    u = -np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
    v = np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
    return np.stack([u, v], axis=1)


def taylor_green(x, t, U, Re):
    """Velocity (n, 2) of the periodic Taylor-Green vortex on the unit square: u_max = U exp(-8 pi^2 t / Re)."""
    return U * np.exp(-taylor_green_decay_rate(Re) * t) * taylor_green_mode(x)


def taylor_green_pressure(x, t, U, Re, rho0=1.0):
    """Pressure (n,) of the Taylor-Green vortex: p = -rho0 U^2 / 4 (cos 4 pi x + cos 4 pi y) exp(-2 b t).

    Balances the advective term of :func:`taylor_green` (the viscous term decays the
    amplitude only); zero mean over the unit square.
    """
    x = np.asarray(x, dtype=np.float64)
    k = 4 * np.pi
    amp = rho0 * U * U / 4.0 * np.exp(-2.0 * taylor_green_decay_rate(Re) * t)
    return -amp * (np.cos(k * x[:, 0]) + np.cos(k * x[:, 1]))


def hydrostatic_pressure(y, H, g, rho0):
    """Hydrostatic pressure (Pa) rho0 g (H - y) below a free surface at height H (m), 0 above.

    Adami, Hu & Adams (2012), Sec. 4.1 (still water in a tank).
    """
    y = np.asarray(y, dtype=np.float64)
    return rho0 * g * np.maximum(H - y, 0.0)
