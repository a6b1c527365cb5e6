"""The bound-constrained QP of unilateral rows: the solvers a name chooses (``qp_solver``), and OSQP.

min 1/2 x A x - s x, x >= lo, posed by the constraint solver in the increment from its warm start
x0 (consph.schemes.constrained.constraint_solver): ``solve(solver, op, r, x0, tol)`` returns
(x - x0, iterations) with r = s - A x0.  ``mprgp`` is the matrix-free fast path
(:func:`consph.schemes.constrained.krylov.mprgp`); ``osqp`` the reference, OSQP (Stellato et al.
2020) on the explicit sparse A with solution polishing; ``auto`` OSQP up to :attr:`AutoQP.max_rows`
constraint rows, MPRGP above (docs/decisions.md, 'OSQP threshold (osqp_max_n)').

References
----------
- Stellato, B., Banjac, G., Goulart, P., Bemporad, A. & Boyd, S. (2020), OSQP: an operator
  splitting solver for quadratic programs, Math. Program. Comput. 12, 637-672.
"""
import numpy as np
import scipy.sparse as sp

from consph.schemes.constrained.constraints import jacobian
from consph.schemes.constrained.krylov import mprgp


class MPRGPQP:
    """Jacobi-scaled MPRGP (consph.schemes.constrained.krylov.mprgp), from zero in the increment."""
    name = "mprgp"

    @staticmethod
    def solve(solver, op, r, x0, tol):
        d = np.zeros(solver.nc)
        it, _ = mprgp(op, r, d, tol, solver.params.cg_max_iter, cache=solver.mprgp_cache, lo=solver.lo - x0,
                      power=solver.power)
        return d, it


class OSQPQP:
    """OSQP on the explicit sparse A (small problems; the reference solver)."""
    name = "osqp"

    @staticmethod
    def solve(solver, op, r, x0, tol):
        s = solver.scene
        J = jacobian(solver.nf, s.kernel, s.h, op.nl, solver.m, solver.rho0, s.dim, solver.nc)
        sol, info = osqp_solve(op.explicit(J), r + op.matvec(x0), x0=x0, eps=min(1e-10, 1e-3 * tol), lo=solver.lo)
        return sol - x0, int(info.iter)


class AutoQP:
    """OSQP up to ``max_rows`` constraint rows, MPRGP above (the retired --set osqp_max_n's value)."""
    name = "auto"
    max_rows = 100

    @classmethod
    def resolve(cls, nc):
        return OSQPQP if nc <= cls.max_rows else MPRGPQP


def osqp_solve(P, s, x0=None, eps=1e-10, max_iter=200000, lo=None):
    """Reference: OSQP on min 1/2 x^T P x - s^T x, x >= lo (default 0); x (polished) and the info.

    P : sparse (n, n) symmetric positive definite (see :meth:`Operator.explicit`).
    """
    import osqp
    n = P.shape[0]
    # scale the objective so that mean(diag P) = 1 (the minimiser is unchanged): A ~ dt^2 is
    # tiny in SI units and OSQP would otherwise declare the problem dual infeasible
    c = 1.0 / float(np.mean(P.diagonal()))
    s = np.asarray(s, np.float64)
    prob = osqp.OSQP()
    polish = "polishing" if tuple(int(v) for v in osqp.__version__.split(".")[:1]) >= (1,) else "polish"
    lo = np.zeros(n) if lo is None else np.asarray(lo, np.float64)
    prob.setup(sp.triu(c * P, format="csc"), -c * s, sp.identity(n, format="csc"),
               lo, np.full(n, np.inf), eps_abs=eps, eps_rel=eps, verbose=False,
               max_iter=max_iter, eps_prim_inf=1e-14, eps_dual_inf=1e-14, **{polish: True})
    if x0 is not None:
        prob.warm_start(x=np.maximum(x0, lo))
    try:
        r = prob.solve(raise_error=False)
    except TypeError:                     # osqp < 1.0
        r = prob.solve()
    return np.maximum(r.x, lo), r.info


def kkt_residual(A_lam, s, lam):
    """max of the KKT violations of min 1/2 lam A lam - s lam, lam >= 0 (same units as s).

    max(-lam), max(s - A lam), max |lam_j (s - A lam)_j| / max(|lam|), as a dict.
    """
    w = s - A_lam
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    return {"primal": float(max(0.0, -lam.min())), "dual": float(max(0.0, w.max())),
            "complementarity": float(np.max(np.abs(lam * w)) / scale)}
