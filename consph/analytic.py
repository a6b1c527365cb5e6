"""Analytic solutions, written once; tests, validation and figures import them.

References
----------
- Morris, J.P., Fox, P.J. & Zhu, Y. (1997), Modeling low Reynolds number
  incompressible flows using SPH, J. Comput. Phys. 136, 214-226, Eqs. 21-22
  (transient plane Poiseuille and Couette flow, series solutions).
- Taylor, G.I. & Green, A.E. (1937), Mechanism of the production of small eddies
  from large ones, Proc. R. Soc. Lond. A 158, 499-521.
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


def taylor_green(x, t, U, Re):
    """Velocity (n, 2) of the periodic Taylor-Green vortex on the unit square: u_max = U exp(-8 pi^2 t / Re)."""
    x = np.asarray(x, dtype=np.float64)
    k = 2 * np.pi
    decay = U * np.exp(-8 * np.pi ** 2 * t / Re)   # nu = U L / Re, k^2 = (2 pi / L)^2, 2 nu k^2 t
    u = -decay * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
    v = decay * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
    return np.stack([u, v], axis=1)
