"""The constraint solver: what every formulation's multiplier solves share.

It owns the solves' caches (MPRGP's norm estimate and power vector, the bounds, the previous
increment, the step's Schwarz preconditioner) and takes the integrator's state as explicit
arguments.  Its services: the summation density of the constraint rows, the operator
A = coef J M^-1 J^T + eps I (:class:`consph.schemes.constrained.operator.Operator`), the
residual, the equality solve by the preconditioner chosen by name
(:data:`consph.schemes.constrained.params.PRECONDITIONERS`), the bound-constrained QP by the QP
solver chosen by name (``QP_SOLVERS``), the position projection, and the step's record.  The
formulations (consph.schemes.constrained.FORMULATIONS) compose these into their stage 4.

Position projection (the ``projection`` formulation's stage 4a, the ``spook`` formulation's
guard).  Linearising sigma(r') = sigma(r) + J (r' - r) = sigma - A dlam with
A = (dt^2/2) J M^-1 J^T gives A dlam = sigma; Gauss-Newton iterations re-evaluate sigma and J at
the corrected positions, r' = r + sum_j Omega_ij dlam_j with Omega_ij = -(dt^2 / (2 m_i))
grad_i sigma_j, until max |sigma| <= tol (RunFailed after max_iter).  dlam is a one-off
correction (post-stabilisation): it changes neither v nor lam, so a kinematic density error (a
sheared lattice's) does not become pressure.

Free surfaces: unilateral rows, sigma <= 0, lam >= 0, lam_j sigma_j = 0, a bound-constrained QP
in the total multiplier; wall rows carry constraints too.  Fully periodic scenes project the
mean mode out.  Why each design choice and default: docs/decisions.md ("The constrained
formulation", "Constraint solver").

References
----------
- Ellero, M., Serrano, M. & Espanol, P. (2007), J. Comput. Phys. 226, 1731-1752.
- Bodin, K., Lacoursiere, C. & Servin, M. (2012), Constraint fluids, IEEE TVCG 18(3), 516-526.
"""

import numpy as np
from numba import njit

from consph.errors import RunFailed
from consph.schemes.constrained.constraints import density, minv_jt_pairs
from consph.schemes.constrained.krylov import power_start
from consph.schemes.constrained.operator import Operator
from consph.schemes.constrained.params import PRECONDITIONERS, QP_SOLVERS
from consph.sph.particles import MOVING_WALL
from consph.sph.surface import NEAR, SURFACE
from consph import jitclock


@njit(cache=True)
def _displace(nf, coef, mjt, x, dr, lo, length, periodic):
    """r_i += dr_i with dr_i = -coef (M^-1 J^T dlam)_i = sum_j Omega_ij dlam_j; wrap periodic axes.
    Serial, like consph.schemes.integrate: memory-bound, and a parallel loop costs a second to compile."""
    dim = x.shape[1]
    for i in range(nf):
        for d in range(dim):
            e = -coef * mjt[i, d]
            dr[i, d] += e
            x[i, d] += e
            if periodic[d]:
                x[i, d] = lo[d] + (x[i, d] - lo[d]) % length[d]


class ConstraintSolver:
    """The multiplier solves' shared services and caches (see the module docstring).

    Parameters
    ----------
    scene : Scene           kernel, h, dim, box, dx
    nf, nc : int            moving (fluid) rows and constraint rows (nc = N with unilateral wall rows)
    m : (N,)                masses (kg)
    rho0 : float            the constraint rest density (kg/m^3)
    unilateral, project     free-surface rows; remove the mean mode (fully periodic scenes)
    params : ConstrainedParams
    """

    STATE = ("dlam_prev", "mprgp_cache", "power", "lo", "stats", "last")
    ROWS = ("dlam_prev", "power", "lo", "target")   # per constraint row: move with a re-sort of the rows
    SCRATCH = ("dr", "dlam", "tmp", "m", "x", "_counts", "target")   # m, x: the integrator's masses and positions
    # (references); _counts: a cache of the summation density's pair counts, unset after a restart (counted again);
    # target: set at every step's start (place_rows)

    # fixed values of retired settings (docs/decisions.md, 'Constrained settings: kept and retired')
    active_rel = 1e-8               # a unilateral multiplier counts as active above active_rel x the largest
    position_compliance = 1e-6      # eps / mean(diag A) of the position solves

    def __init__(self, scene, nf, nc, m, rho0, unilateral, project, params):
        self.scene, self.nf, self.nc, self.m, self.rho0 = scene, nf, nc, m, rho0
        self.unilateral, self.project, self.params = unilateral, project, params
        dim = scene.dim
        qp = QP_SOLVERS[params.qp_solver]
        self.qp_choice = qp.resolve(nc) if hasattr(qp, "resolve") else qp
        self.precond = PRECONDITIONERS[params.precond]
        self.dr = np.zeros((nf, dim))           # the step's position correction sum_j Omega_ij dlam_j
        self.dlam = np.zeros(nc)                # the step's position multiplier increment
        self.tmp = np.zeros((nf, dim))
        self._counts = np.zeros(nc, dtype=np.int64)   # the summation density's pair counts, and where they hold
        self._counts_at = None
        # walls at rest for good (no bodies, no moving walls, no wall velocity such as a lid's): the operator's wall
        # rows then store no pairs of two walls, exact zeros in every use (constraints.pair_gradients)
        pa = scene.particles
        still = not scene.bodies and not np.any(pa.kind == MOVING_WALL) and not np.any(pa.v[nf:])
        self.held = nf if still and nc > nf else None
        self.dlam_prev = np.zeros(nc)           # warm start of the next step's first position solve
        self.mprgp_cache = {}                   # MPRGP's norm estimate and guard count
        self.power = power_start(nc)            # MPRGP's power-iteration vector, continued across solves
        self.lo = np.zeros(nc)                  # lower bounds of the multipliers (unilateral: 0 or -inf)
        self.target = np.zeros(nc)              # the rows' target sigma (rows by place: a kept kernel-tail deficit)
        self.sw = None                          # the step's Schwarz preconditioner, when built
        self.x = None                           # the positions being projected
        self.last = {}
        self.stats = dict(gn_iters=0, cg_iters=0, vel_iters=0, solve_s=0.0, max_residual=0.0, qp_solver=None)

    def begin(self, x, step=None, t=None):
        """A new step's solves on positions ``x`` (N, dim): the step's Schwarz preconditioner is built anew;
        ``step`` and ``t`` (s), the step's, name a failure."""
        self.sw = None
        self.x = x
        self.at = (step, t)

    # ------------------------------------------------------------------ pieces
    def place_rows(self, place, sigma):
        """Rows by place (base module docstring, 'Rows by place') from the fluid rows' ``place`` (nf,) and the step's
        starting ``sigma`` (nc,): lo = 0 on SURFACE rows and walls, -inf on the others; target = min(sigma, 0) on
        NEAR rows (their kernel-tail deficit, kept), 0 elsewhere.  The solves then take sigma - target."""
        nf = self.nf
        self.lo[:nf] = np.where(place == SURFACE, 0.0, -np.inf)
        self.lo[nf:] = 0.0
        self.target[:nf] = np.where(place == NEAR, np.minimum(sigma[:nf], 0.0), 0.0)
        self.target[nf:] = 0.0

    def residual(self, sigma, total=None):
        """Constraint violation: max |sigma| on equality rows (mean removed in fully periodic
        scenes); on unilateral rows max sigma^+ and, where the position multiplier ``total``
        (lam^n + dlam) is active, |sigma_j| (complementarity)."""
        if self.unilateral:
            uni = self.lo == 0.0
            r = float(np.abs(sigma[~uni]).max()) if (~uni).any() else 0.0
            r = max(r, float(sigma[uni].max()) if uni.any() else 0.0, 0.0)
            if total is not None and total.max() > 0.0:
                act = uni & (total > self.active_rel * total.max())   # below it: zero to the QP's precision
                if act.any():
                    r = max(r, float(np.abs(sigma[act]).max()))
            return r
        if self.project:
            return float(np.abs(sigma - sigma.mean()).max())
        return float(np.abs(sigma).max())

    def summation_density(self, nl, rho):
        """The summation density of the constraint rows at the lists ``nl`` into ``rho[:nc]`` (kg/m^3); the rows'
        pair counts are kept for an operator built at the same lists and positions (its counting pass skipped)."""
        s, nc = self.scene, self.nc
        density(nc, s.kernel, s.h, nl, self.m, s.dim, rho[:nc], counts=self._counts, held=self.held)
        self._counts_at = (nl, nl.geometry()[0].copy())

    def operator(self, nl, coef, eps_rel, eps=None, ju=None):
        """A = coef J M^-1 J^T + eps I at the lists ``nl`` (consph.schemes.constrained.operator.Operator),
        eps = eps_rel mean(diag) or ``eps`` itself; ``ju`` = (u, out): J u into out from the same pass."""
        s = self.scene
        at = self._counts_at
        counts = self._counts if at is not None and at[0] is nl and np.array_equal(at[1], nl.geometry()[0]) else None
        op = Operator(self.nf, s.kernel, s.h, s.dim, nl, self.m, self.rho0, coef, self.project, nc=self.nc,
                      eps_rel=eps_rel, eps=eps, counts=counts, ju=ju, held=self.held)
        if not np.any(op.diag - op.eps > 0.0):
            # no row couples to a moving particle: every fluid particle is out of the others' (and the walls') reach
            step, t = getattr(self, "at", (None, None))
            raise RunFailed("constraint solve", step, t, 0,
                            "no constraint row has a neighbour within the kernel support: the fluid has flown apart",
                            "the liquid did not hold together: with a free surface, rows that clip tension "
                            "(unilateral) let it fly apart; check the initial state and the free-surface rows")
        return op

    def qp(self, op, r, x0, tol):
        """Bound-constrained QP min 1/2 x A x - s x, x >= lo, s = r + A x0, from x0: (x - x0, iterations).

        In the increment d = x - x0 it reads min 1/2 d A d - r d, d >= lo - x0, which MPRGP
        solves from d = 0 without the two products of A x0 and of the first gradient.
        """
        self.stats["qp_solver"] = self.qp_choice.name
        return self.precond.qp(self, self.qp_choice, op, r, x0, tol)

    def cg(self, op, b, x, tol):
        """Equality solve op x = b in place; iterations."""
        return self.precond.solve(self, op, b, x, tol)

    def apply(self, dt, op, x, v, f, lam):
        """The velocity change of a multiplier increment ``x`` (nc,): v -= dt M^-1 J^T x on the fluid rows,
        f^n -= M^-1 J^T x (f carries lam^{n+1}), lam += x."""
        nf, nc = self.nf, self.nc
        minv_jt_pairs(nf, nc, op.gptr, op.gidx, op.gvec, self.m, x, self.tmp)      # M^-1 J^T dlam
        v[:nf] -= dt * self.tmp
        f -= self.tmp
        lam[:nc] += x

    def record(self, step, t, dt, res0, res, k, its, vel_its, lam, t0):
        """The step's record (``last``) and the run's totals (``stats``)."""
        active = int(np.count_nonzero(lam[:self.nc] > 0.0)) if self.unilateral else 0
        el = jitclock.now() - t0      # the JIT left out (consph.jitclock)
        self.last = dict(step=step, t=t, dt=dt, residual_before=res0, residual_after=res,
                         gn_iters=k, cg_iters=its, vel_iters=vel_its, active=active, solve_s=el)
        st = self.stats
        st["gn_iters"] += k
        st["cg_iters"] += its
        st["vel_iters"] += vel_its
        st["solve_s"] += el
        st["max_residual"] = max(st["max_residual"], res)
        return self.last

    # ------------------------------------------------------------------ the position projection
    def project_positions(self, dt, x, rho, lam_all, neighbours, step, t, tol=None):
        """Gauss-Newton: A dlam = sigma(r), r += sum_j Omega_ij dlam_j until max |sigma| <= tol
        (default: params.tol).

        A = (dt^2/2) J M^-1 J^T with J at the current iterate, sigma less the rows' ``target``.  Unilateral: the total
        lam^n + dlam >= 0 with sigma(r') <= 0.  Returns (residual before, residual after,
        iterations, inner iterations).
        """
        s, prm, nf, nc = self.scene, self.params, self.nf, self.nc
        b = s.box
        coef = 0.5 * dt * dt
        lam = lam_all[:nc]
        self.dr[:] = 0.0
        self.dlam[:] = 0.0
        res0, k, its = None, 0, 0
        tol = prm.tol if tol is None else tol
        tol_in = prm.cg_fraction * tol
        while True:
            nl = neighbours.update(x)
            self.summation_density(nl, rho)
            sigma = rho[:nc] / self.rho0 - 1.0 - self.target
            res = self.residual(sigma, None if k == 0 else lam + self.dlam)
            res0 = res if res0 is None else res0
            if res <= tol:
                return res0, res, k, its
            if k == prm.max_iter:
                raise RunFailed("constraint solve", step, t, int(np.argmax(np.abs(sigma))),
                                f"max residual {res:.3g} > tol {tol:g} after {k} Gauss-Newton iterations "
                                f"({its} inner iterations)", "raise max_iter, loosen tol or reduce cfl")
            op = self.operator(nl, coef, self.position_compliance)
            if self.unilateral:
                # the total position multiplier lam + dlam + d >= 0: min 1/2 d A d - sigma d
                d, it = self.qp(op, sigma, lam + self.dlam, tol_in)
                its += it
            else:
                d = self.dlam_prev.copy() if (k == 0 and prm.warm_start) else np.zeros(nc)
                its += self.cg(op, sigma, d, tol_in)
            if k == 0:
                self.dlam_prev[:] = d
            self.dlam += d
            # r' = r^{n+1} + sum_j Omega_ij dlam_j, Omega_ij = -(dt^2/(2 m_i)) grad_i sigma_j
            minv_jt_pairs(nf, nc, op.gptr, op.gidx, op.gvec, self.m, d, self.tmp)
            _displace(nf, coef, self.tmp, x, self.dr, b.lo, b.length, b.periodic)
            k += 1
