"""The Krylov methods of the multiplier solves: preconditioned CG (equality rows), MPRGP (unilateral rows).

Both work on an :class:`consph.schemes.constrained.operator.Operator` A, matrix-free.

(a) equality constraints: preconditioned conjugate gradients (Hestenes & Stiefel 1952),
    Jacobi or the additive Schwarz preconditioner of :mod:`consph.schemes.constrained.schwarz`, warm-started,
    stopped when max |b - A lam| <= tol_abs; a cold start (x = 0) skips the product of the
    initial residual.
(b) unilateral constraints (free surfaces): min 1/2 lam^T A lam - s^T lam, lam >= 0,
    whose KKT conditions are lam >= 0, s - A lam <= 0, lam_j (s - A lam)_j = 0.
    Fast path: MPRGP (Dostal & Schoberl 2005, Algorithm 3.1; Dostal 2009, Sec. 7),
    matrix-free, on the Jacobi-scaled problem y = D^{1/2} lam (a positive diagonal
    scaling keeps the bound lam >= 0 a bound).  Its expansion step is ``abar`` over the
    power-iteration estimate of ||A~|| (the theory allows up to 2 / ||A~||), guarded: an
    expansion that raises the cost is undone and the step halved (docs/decisions.md,
    'MPRGP expansion step (abar)').  The callers (consph.schemes.constrained.constraint_solver) pose the
    QP in the increment from their warm start, so MPRGP starts from zero and needs no product
    for its first gradient, and the norm estimate continues the previous solve's power vector
    for ``npow_warm`` steps (docs/decisions.md, 'MPRGP increment form and power iteration').
    The stopping test is a max-norm one (max |g^P| <= tol), while Dostal's proportioning test
    compares 2-norms, so a proportioning step (an exact line search along the chopped
    gradient) is also taken when the bound rows' max |g^P| exceeds ``proportion_max`` times
    the free rows' and the tolerance: a few bound rows with a negative gradient can otherwise
    hold the stopping test while MPRGP stays in conjugate-gradient steps (docs/decisions.md,
    'Max-norm proportioning').  The reference solver, OSQP on the explicit A:
    :mod:`consph.schemes.constrained.qp`.

Every reduction is serial (fixed order), the sweeps are parallel gathers, so the
iterates are bit-identical for any number of threads.

References
----------
- Hestenes, M.R. & Stiefel, E. (1952), Methods of conjugate gradients for solving
  linear systems, J. Res. Natl. Bur. Stand. 49, 409-436.
- Dostal, Z. & Schoberl, J. (2005), Minimizing quadratic functions subject to bound
  constraints with the rate of convergence and finite termination, Comput. Optim.
  Appl. 30, 23-43.
- Dostal, Z. (2009), Optimal Quadratic Programming Algorithms, Springer.
- Bodin, K., Lacoursiere, C. & Servin, M. (2012), Constraint fluids, IEEE TVCG 18(3), 516-526.
"""
import numpy as np
from numba import njit

from consph.schemes.constrained.operator import _matvec, _remove_mean
from consph.schemes.constrained.schwarz import _apply as _schwarz_apply


@njit(cache=True)
def _dot(a, b):
    s = 0.0
    for j in range(a.size):
        s += a[j] * b[j]
    return s


@njit(cache=True)
def _amax(a):
    s = 0.0
    for j in range(a.size):
        s = max(s, abs(a[j]))
    return s


@njit(cache=True)
def _precondition(r, diag, sw, z):
    """z = M^-1 r: Jacobi (``sw`` None) or additive Schwarz (``sw`` = consph.schemes.constrained.schwarz.Schwarz.args())."""
    if sw is None:
        for j in range(r.size):
            z[j] = r[j] / diag[j]
    else:
        _schwarz_apply(sw[0], sw[1], sw[2], sw[3], sw[4], sw[5], r, z)


@njit(cache=True)
def _pcg(nc, nmove, gptr, gidx, gvec, m, coef, eps, project,
         b, x, diag, tol, maxit, sw):
    """PCG on A x = b in place on ``x`` (Jacobi, or Schwarz ``sw``); returns (iterations, max |b - A x|)."""
    tmp = np.empty((nmove, gvec.shape[1]))
    r = np.empty(nc)
    z = np.empty(nc)
    p = np.empty(nc)
    Ap = np.empty(nc)
    if project:
        _remove_mean(b)
        _remove_mean(x)
    if _amax(x) > 0.0:
        _matvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, project, x, tmp, Ap)
        for j in range(nc):
            r[j] = b[j] - Ap[j]
    else:                                   # cold start: r = b, no product
        for j in range(nc):
            r[j] = b[j]
    res = _amax(r)
    if res <= tol:
        return 0, res
    _precondition(r, diag, sw, z)
    if project:
        _remove_mean(z)
    for j in range(nc):
        p[j] = z[j]
    rz = _dot(r, z)
    it = 0
    while it < maxit:
        _matvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, project, p, tmp, Ap)
        pAp = _dot(p, Ap)
        if pAp <= 0.0:
            break
        alpha = rz / pAp
        for j in range(nc):
            x[j] += alpha * p[j]
            r[j] -= alpha * Ap[j]
        it += 1
        res = _amax(r)
        if res <= tol:
            break
        _precondition(r, diag, sw, z)
        if project:
            _remove_mean(z)
        rz_new = _dot(r, z)
        beta = rz_new / rz
        rz = rz_new
        for j in range(nc):
            p[j] = z[j] + beta * p[j]
    return it, res


def cg(op, b, x, tol, maxit, schwarz=None):
    """Solve op x = b in place on ``x`` (warm start); (iterations, max residual).

    ``schwarz``: a consph.schemes.constrained.schwarz.Schwarz preconditioner of ``op`` (default: Jacobi)."""
    b = np.array(b, dtype=np.float64)
    sw = None if schwarz is None else schwarz.args()
    it, res = _pcg(*op.args(), b, x, op.diag, float(tol), int(maxit), sw)
    return int(it), float(res)


# ---------------------------------------------------------------------------------------
# unilateral: MPRGP on the Jacobi-scaled problem
# ---------------------------------------------------------------------------------------

@njit(cache=True)
def _smatvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, y, sy, tmp, out):
    """out = S A S y (S = D^{-1/2})."""
    for j in range(nc):
        sy[j] = S[j] * y[j]
    _matvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, False, sy, tmp, out)
    for j in range(nc):
        out[j] *= S[j]


@njit(cache=True)
def _gradient(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, y, ly, bt,
              sy, tmp, g, p):
    """g = A~ y - b~ and p = its free part (zero where y sits on its bound ly)."""
    _smatvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, y, sy, tmp, g)
    for j in range(nc):
        g[j] -= bt[j]
        p[j] = g[j] if y[j] > ly[j] else 0.0


@njit(cache=True)
def _mprgp(nc, nmove, gptr, gidx, gvec, m, coef, eps,
           s, x, diag, tol, maxit, gamma_p, lmax_hint, lo, pw, npow, prop_max, abar0):
    """MPRGP (Dostal & Schoberl 2005, Alg. 3.1) for min 1/2 x^T A x - s^T x, x >= 0, in place on x.

    Works on y = D^{1/2} x, A~ = S A S, b~ = S s, S = D^{-1/2}.  Stops when the projected
    gradient of the unscaled problem satisfies max |g^P| <= tol.  Returns
    (matrix-vector products, max |g^P|, the estimate of ||A~||, guarded expansions undone).  ``lo``: lower bounds
    (0 for a unilateral row, -inf for an equality row, which MPRGP then treats as free).  ``prop_max`` > 0:
    a proportioning step also where the rows at their bound hold the (max-norm) stopping criterion,
    max |beta| > prop_max max |phi| and > tol.  ``pw`` (nc,):
    the power-iteration vector, in and out, iterated ``npow`` times: ``lmax_hint`` > 0 (an earlier
    estimate for a nearby configuration) allows a short iteration, and the larger of the two
    estimates is used.
    """
    S = np.empty(nc)
    y = np.empty(nc)
    bt = np.empty(nc)
    g = np.empty(nc)
    p = np.empty(nc)
    Ap = np.empty(nc)
    phi = np.empty(nc)
    beta = np.empty(nc)
    sy = np.empty(nc)
    tmp = np.empty((nmove, gvec.shape[1]))
    ly = np.empty(nc)
    ysave = np.empty(nc)
    gsave = np.empty(nc)
    for j in range(nc):
        S[j] = 1.0 / np.sqrt(diag[j])
        ly[j] = lo[j] / S[j]
        y[j] = max(x[j] / S[j], ly[j])
        bt[j] = S[j] * s[j]
    # ||A~|| by power iteration (diag A~ = 1, so ||A~|| >= 1), continued from the previous solve's vector
    for j in range(nc):
        p[j] = pw[j]
    lmax = max(1.0, lmax_hint)
    for _ in range(npow):
        nrm = np.sqrt(_dot(p, p))
        for j in range(nc):
            p[j] /= nrm
        _smatvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, p, sy, tmp, Ap)
        lmax = max(lmax, np.sqrt(_dot(Ap, Ap)))
        for j in range(nc):
            p[j] = Ap[j]
    nrm = np.sqrt(_dot(p, p))
    for j in range(nc):
        pw[j] = p[j] / nrm
    # the expansion step: abar / ||A~||, within Dostal's (0, 2/||A~||] while the estimate is within
    # 5 % of the norm; an expansion that raises the cost (a low estimate) is undone and abar halved
    abar = abar0 / lmax
    nhalf = 0
    nmv = npow
    zero = True
    for j in range(nc):
        if y[j] != 0.0:
            zero = False
            break
    if zero:
        # a start from zero (the increment form of consph.schemes.constrained.constraint_solver): g = -b~, no product
        for j in range(nc):
            g[j] = -bt[j]
            p[j] = g[j] if y[j] > ly[j] else 0.0
    else:
        _gradient(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, y, ly, bt,
                  sy, tmp, g, p)
        nmv += 1
    res = 0.0
    while True:
        # free gradient phi, chopped gradient beta, proportioning test, residual
        bb = 0.0
        pt = 0.0
        rf = 0.0                                         # max |g^P| over the free rows (unscaled)
        rb = 0.0                                         # ... over the rows at their bound
        for j in range(nc):
            if y[j] > ly[j]:
                phi[j] = g[j]
                beta[j] = 0.0
                pt += min((y[j] - ly[j]) / abar, phi[j]) * phi[j]
                rf = max(rf, abs(g[j]) / S[j])
            else:
                phi[j] = 0.0
                beta[j] = min(g[j], 0.0)
                bb += beta[j] * beta[j]
                rb = max(rb, abs(beta[j]) / S[j])
        res = max(rf, rb)
        if res <= tol or nmv >= maxit:
            break
        # proportional iterate (Dostal's test, 2-norms), unless the bound rows hold the max-norm stopping
        # criterion (rb > prop_max rf, rb > tol): then release them first (``proportion_max``)
        if bb <= gamma_p * gamma_p * pt and (prop_max <= 0.0 or rb <= prop_max * rf or rb <= tol):
            _smatvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, p, sy, tmp, Ap)
            nmv += 1
            pAp = _dot(p, Ap)
            if pAp <= 0.0:
                break
            acg = _dot(g, p) / pAp
            af = np.inf
            for j in range(nc):
                if p[j] > 0.0:
                    af = min(af, (y[j] - ly[j]) / p[j])
            if acg <= af:
                # conjugate gradient step
                for j in range(nc):
                    y[j] = max(y[j] - acg * p[j], ly[j])
                    g[j] -= acg * Ap[j]
                num = 0.0
                for j in range(nc):
                    num += (g[j] if y[j] > ly[j] else 0.0) * Ap[j]
                gam = num / pAp
                for j in range(nc):
                    p[j] = (g[j] if y[j] > ly[j] else 0.0) - gam * p[j]
            else:
                # expansion step: feasible half step, then a projected gradient step
                f0 = 0.0
                for j in range(nc):
                    y[j] = max(y[j] - af * p[j], ly[j])
                    g[j] -= af * Ap[j]
                    f0 += y[j] * (g[j] - bt[j])          # 2 f(y) = y . (g - b~)
                    ysave[j] = y[j]
                    gsave[j] = g[j]
                for j in range(nc):
                    y[j] = max(y[j] - abar * (g[j] if y[j] > ly[j] else 0.0), ly[j])
                _gradient(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, y,
                          ly, bt, sy, tmp, g, p)
                nmv += 1
                f1 = 0.0
                for j in range(nc):
                    f1 += y[j] * (g[j] - bt[j])
                if f1 > f0 + 1e-12 * abs(f0):
                    # longer than 2/||A~|| allows (the norm estimate was low): back to the half step,
                    # and halve the step length for the rest of the solve
                    abar *= 0.5
                    nhalf += 1
                    for j in range(nc):
                        y[j] = ysave[j]
                        g[j] = gsave[j]
                        p[j] = g[j] if y[j] > ly[j] else 0.0
        else:
            # proportioning step along the chopped gradient
            _smatvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, S, beta, sy, tmp, Ap)
            nmv += 1
            dAd = _dot(beta, Ap)
            if dAd <= 0.0:
                break
            a = _dot(g, beta) / dAd
            for j in range(nc):
                y[j] = max(y[j] - a * beta[j], ly[j])
                g[j] -= a * Ap[j]
            for j in range(nc):
                p[j] = g[j] if y[j] > ly[j] else 0.0
    for j in range(nc):
        x[j] = S[j] * y[j]
    return nmv, res, lmax, nhalf


def power_start(n):
    """The fixed start vector of MPRGP's power iteration, (n,)."""
    return 1.0 + 0.5 * np.sin(1.0 + 7.3 * np.arange(n))


def mprgp(op, s, x, tol, maxit, gamma=1.0, cache=None, lo=None, power=None, abar=1.9, npow_warm=1, npow_cold=5,
          proportion_max=1.0):
    """Unilateral solve, fast path, in place on ``x`` (warm start); (matvecs, max |g^P|).

    ``cache``: a dict kept by the caller across solves; it carries the norm estimate of
    the Jacobi-scaled operator (which does not depend on dt) from one solve to the next, and
    counts in "undone" the expansion steps the guard undid.
    ``power`` (nc,): the power-iteration vector kept by the caller across solves (in and out;
    with a norm in ``cache`` a solve continues it for ``npow_warm`` steps, a fresh vector takes
    ``npow_cold``); None: a fresh one.  ``abar``: the expansion step x 1 / ||A~|| (Dostal allows up to
    2); ``proportion_max``: the max-norm proportioning factor (module docstring).  Their values were
    --set names until retired (docs/decisions.md, 'MPRGP expansion step (abar)', 'MPRGP increment form
    and power iteration (npow_warm, npow_cold)', 'Max-norm proportioning (proportion_max)').
    """
    if op.project:
        raise ValueError("unilateral solves are for free-surface (non-periodic) scenes")
    hint = 0.0 if cache is None else cache.get("lmax", 0.0)
    fresh = power is None or power.shape != (op.n_rows,)
    if fresh:
        power = power_start(op.n_rows)
    npow = 30 if hint <= 0.0 else (npow_cold if fresh else npow_warm)
    lo = np.zeros(op.n_rows) if lo is None else np.asarray(lo, np.float64)
    nmv, res, lmax, nhalf = _mprgp(*op.args()[:-1], np.asarray(s, np.float64), x, op.diag, float(tol), int(maxit),
                                   float(gamma), float(hint), lo, power, npow, float(proportion_max), float(abar))
    if cache is not None:
        cache["lmax"] = 0.99 * lmax        # decays: a shrinking norm is followed too
        cache["undone"] = cache.get("undone", 0) + nhalf    # expansions the guard undid (a low norm estimate)
    return int(nmv), float(res)
