"""Algebraic-multigrid preconditioning of the multiplier solves (optional extra ``amg``: pyamg).

The operator A = (dt^2/2) J M^-1 J^T + eps I of :mod:`consph.schemes.constrained.solvers` is a discrete
Laplacian of the multipliers in disguise: its condition number grows like N^(2/d)
and a pressure field that spans the domain (a hydrostatic column) needs Jacobi-
preconditioned CG iterations growing like N^0.5 in 2D.  Smoothed aggregation (Vanek,
Mandel & Brezina 1996) on the explicit sparse A gives a V-cycle preconditioner whose
CG iteration count is nearly independent of N (pyamg, Olson & Schroder 2018).

Cost and reuse.  Assembling A (the sparse J and the product J M^-1 J^T) and the
setup of the hierarchy cost tens of matrix-free products; a preconditioner needs only
to be symmetric positive definite and close to A, not equal to it, so one hierarchy
is kept across steps (:class:`AMGCache`) and rebuilt when the number of rows changes
or when a solve needed more than ``amg_rebuild_iters`` iterations (the particles moved
away from the configuration it was built on).

Unilateral problems (min 1/2 x A x - s x, x >= lo): :func:`active_set_qp` guesses the
active set from the warm start (rows at their bound stay there), solves the equality
system on the free rows by AMG-preconditioned CG, in primal-dual active-set rounds (the preconditioner restricted to the
free rows, a principal submatrix of the SPD M^-1, is SPD), and accepts the result if
it satisfies the KKT conditions to ``tol`` (free rows feasible, the gradient of the
rows at their bound non-negative).  Otherwise it clips to the bounds and MPRGP
(:func:`consph.schemes.constrained.solvers.mprgp`) finishes from there, so the answer always satisfies
the same stopping test as MPRGP alone.

Measured not to pay on this operator, and kept for the comparison: its slow modes are the
near-null oscillatory modes of J^T (the checkerboard), which the relaxation does not smooth
and the coarse level does not represent; local exact solves do
(:mod:`consph.schemes.constrained.schwarz`; docs/decisions.md, 'Preconditioners: Schwarz,
Jacobi, AMG').

References
----------
- Vanek, P., Mandel, J. & Brezina, M. (1996), Algebraic multigrid by smoothed
  aggregation for second and fourth order elliptic problems, Computing 56, 179-196.
- Olson, L.N. & Schroder, J.B. (2018), PyAMG: algebraic multigrid solvers in Python
  v4.0, https://github.com/pyamg/pyamg.
- Hestenes, M.R. & Stiefel, E. (1952), J. Res. Natl. Bur. Stand. 49, 409-436.
- Hintermueller, M., Ito, K. & Kunisch, K. (2003), The primal-dual active set strategy as a
  semismooth Newton method, SIAM J. Optim. 13, 865-888.
"""
import numpy as np
import scipy.sparse as sp

from consph.schemes.constrained.constraints import jacobian
from consph.errors import ParameterError


def require_pyamg():
    """Import pyamg or raise ParameterError naming the extra."""
    try:
        import pyamg
    except ImportError as e:                                   # pragma: no cover - depends on the install
        raise ParameterError("precond", "amg", "jacobi (pyamg is not installed: pip install 'consph[amg]')") from e
    return pyamg


def explicit(op, scene, nl, m, rho0):
    """coef J M^-1 J^T + eps I as CSR (nc, nc), the matrix of ``op`` (consph.schemes.constrained.solvers.Operator)."""
    J = jacobian(op.nmove, scene.kernel, scene.h, nl, m, rho0, scene.dim, op.nf)
    minv = np.repeat(1.0 / m[:op.nmove], scene.dim)
    A = op.coef * (J @ sp.diags(minv) @ J.T) + op.eps * sp.identity(op.nf)
    return sp.csr_matrix(A)


class AMGCache:
    """A smoothed-aggregation hierarchy kept across solves; see the module docstring."""

    def __init__(self, rebuild_iters=40):
        self.ml, self.n, self.stale, self.builds, self.setup_s = None, -1, True, 0, 0.0
        self.rebuild_iters = rebuild_iters    # a solve needing more CG iterations rebuilds the hierarchy next time

    def get(self, op, scene, nl, m, rho0):
        """The V-cycle for ``op``, rebuilt when stale or of another size."""
        if self.ml is None or self.stale or self.n != op.nf:
            import time
            pyamg = require_pyamg()
            t0 = time.perf_counter()
            A = explicit(op, scene, nl, m, rho0)
            # scale to unit mean diagonal: A ~ dt^2 is tiny in SI units, aggregation thresholds are relative anyway
            self.scale = float(A.diagonal().mean())
            self.ml = pyamg.smoothed_aggregation_solver(A / self.scale, max_coarse=200)
            self.n, self.stale = op.nf, False
            self.builds += 1
            self.setup_s += time.perf_counter() - t0
        return self

    def apply(self, r):
        """z ~ A^-1 r by one V-cycle."""
        return self.ml.solve(r / self.scale, x0=np.zeros_like(r), tol=1e-30, maxiter=1, cycle="V")

    def note(self, iters):
        if iters > self.rebuild_iters:
            self.stale = True


def pcg(matvec, b, x, tol, maxit, prec, free=None, project=False):
    """Preconditioned CG on A x = b (rows ``free``; the others held) in place on x.

    Stops when max |b - A x| over the free rows <= tol.  ``prec(r)`` applies the
    preconditioner to a full-length vector (zeros outside ``free``).  Returns
    (iterations, residual).
    """
    def restrict(v):
        if free is not None:
            v[~free] = 0.0
        if project:
            v -= v.mean()
        return v

    r = restrict(b - matvec(x))
    res = float(np.abs(r).max())
    it = 0
    if res <= tol:
        return it, res
    z = restrict(prec(r))
    p = z.copy()
    rz = float(r @ z)
    while it < maxit:
        Ap = restrict(matvec(p))
        pAp = float(p @ Ap)
        if pAp <= 0.0:
            break
        a = rz / pAp
        x += a * p
        r -= a * Ap
        it += 1
        res = float(np.abs(r).max())
        if res <= tol:
            break
        z = restrict(prec(r))
        rz_new = float(r @ z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return it, res


def active_set_qp(op, s, x, lo, tol, maxit, amg, mprgp, cache, rounds=3):
    """min 1/2 x A x - s x, x >= lo, in place on x (warm start); (products, residual).

    Primal-dual active-set rounds (Hintermueller, Ito & Kunisch 2003, Alg. 1, with the
    sets from the clipped iterate): the free rows are those above their bound or with
    a negative gradient; AMG-PCG on them; KKT check.  After ``rounds`` without success,
    MPRGP (``mprgp(op, s, x, tol, maxit, cache=, lo=)``) finishes from the clipped iterate.
    """
    np.maximum(x, lo, out=x)
    free = x > lo
    its = 0
    for _ in range(rounds):
        it, _ = pcg(op.matvec, s, x, tol, maxit, amg.apply, free=free)
        amg.note(it)
        bad = x < lo
        np.maximum(x, lo, out=x)
        g = op.matvec(x) - s
        its += it + 2
        at_lo = x <= lo
        kkt = float(max(np.abs(g[~at_lo]).max(initial=0.0), (-np.minimum(g[at_lo], 0.0)).max(initial=0.0)))
        if kkt <= tol:
            return its, kkt
        free = ~at_lo | (g < -tol)
        if not bad.any() and np.array_equal(free, ~at_lo):
            break
    it2, res = mprgp(op, s, x, tol, maxit, cache=cache, lo=lo)
    return its + it2, res
