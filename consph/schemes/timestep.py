"""Stable time-step limits (s).

- acoustic: dt <= C_cfl h / (c0 + |v|max)   (Monaghan 1992, Sec. 10; Morris et al. 1997, Eq. 31, C = 0.25)
- viscous:  dt <= C_v / lambda_max           (lambda_max: largest eigenvalue magnitude of the
            discrete viscous operator, by power iteration; see below)
- force:    dt <= 0.25 sqrt(h / |f|max)     (Monaghan 1992, Sec. 10; Morris et al. 1997, Eq. 30)
- flow:     dt <= C_cfl h / |v|max          (incompressible schemes: no sound speed)

Why not Morris et al.'s (1997, Eq. 32) dt <= 0.125 h^2 / nu: the seed's predictor-corrector
reuses f^n from the previous predicted state and is stable only for -1 <= lambda dt <= 0, half
Heun's interval, so the limit uses the operator's own largest eigenvalue, with C_v = 0.8 < 1
(docs/decisions.md, 'Viscous time-step limit').
"""
import math

VISCOUS_C = 0.8
FORCE_C = 0.25


def limits(h, cfl, visc_eig=0.0, fmax=0.0, c0=None, vmax=0.0, u_ref=None):
    """Dict name -> dt limit; ``c0`` for the acoustic limit, else the flow limit on max(vmax, u_ref).

    ``visc_eig``: largest |eigenvalue| (1/s) of the viscous operator, 0 without viscosity.
    """
    out = {}
    if c0 is not None:
        out["acoustic"] = cfl * h / (c0 + vmax)
    else:
        u = max(vmax, u_ref or 0.0)
        if u > 0.0:
            out["flow"] = cfl * h / u
    if visc_eig > 0.0:
        out["viscous"] = VISCOUS_C / visc_eig
    if fmax > 0.0:
        out["force"] = FORCE_C * math.sqrt(h / fmax)
    return out


def forced_or_stable(forced, lim):
    """The forced dt if given, else the smallest of the limits ``lim`` (name -> s)."""
    return forced if forced is not None else min(lim.values())


def check_forced(forced, lim):
    """ParameterError if a forced dt exceeds the smallest stability limit."""
    if forced is None:
        return
    from consph.errors import ParameterError
    name = min(lim, key=lim.get)
    if forced > lim[name]:
        raise ParameterError("dt", forced, f"<= the {name} stability limit {lim[name]:.4g} s")
