"""The two projections of the constrained step (stage 4 of :mod:`consph.schemes.constrained.integrator`).

(a) Linearising sigma(r') = sigma(r^{n+1}) + J (r' - r^{n+1}) = sigma - A dlam with
A = (dt^2/2) J M^-1 J^T gives A dlam = sigma; Gauss-Newton iterations re-evaluate
sigma and J at the corrected positions until max |sigma| <= tol (``tol``), RunFailed
after ``max_iter``.  The position increment dlam is a one-off correction: it changes
neither v nor lam (post-stabilisation).  A kinematic density error, such as the
lattice-sum modulation of a sheared lattice in Poiseuille flow, must not become
pressure: with the seed's velocity kick on top of the projection that channel blew up
(residual 1e-2, |v_y| = 40 v_max).

(b) The predictor and corrector applied lam^n for dt/2 each, so dmu replaces lam^n
by lam^{n+1} over the whole step: v'' = v' - dt M^-1 J^T dmu, the seed's factor
(2/dt) Omega.  Taking dt/2 instead (RATTLE's end-of-step half; Andersen 1983) makes a
pressure error e come back as -e the next step, which never decays (measured on a
still column: a constant residual of 6.7e-3 per step).

Velocity correction of the seed alone.  The seed kicks the velocity by (2/dt) dr.
For a field that compresses the fluid (J v > 0) the predictor makes sigma ~ dt J v,
the position solve returns J dr = -dt J v, and the kick changes J v by -2 J v: the
divergence is reversed (approach turns into separation), not removed
(tests/test_constrained.py measures J v' / J v = -1.0; with the projection ~1e-6).

Free surfaces (scene.has(FreeSurface)): the constraints are unilateral, sigma <= 0,
lam >= 0, lam_j sigma_j = 0, a bound-constrained QP in the total multiplier (see
:mod:`consph.schemes.constrained.solvers`), and the wall particles carry constraints too (their density,
fluid and wall neighbours counted, may not exceed rho0), so their multipliers are the
wall pressure; they start from the wall pressure of the initial fluid pressure
(Adami et al. 2012, Eq. 27) where the wall row is active, which halves the first
step's position iterations on a hydrostatic column (49 against 100).  Without wall
multipliers a still column compacted (kinetic energy 4e-3 of its potential energy,
pressure errors of 200 %); with them 1e-6 .. 5e-6 and about 5 % row-averaged.  The
velocity projection allows a surface particle to close its density deficit in one
step: (J v'')_j <= -min(sigma_j, 0)/dt.

What drives the still column's pressure noise (measured, 20 x 20, 60 steps): this
gap term.  With it set to zero the per-particle pressure error fell from 14 - 77 % to
4.5 %, the kinetic energy from 4.5e-6 to 5e-7 and the velocity iterations six-fold
(3186 to 555), but the dam break's front then lags (RMS error 42 % against 9 %):
without it a particle with a kernel deficit may never approach another, so it stays.
The gap lets surface particles sink into the layer below until their summation density
reaches rho0 (surface compaction), and the disturbance excites the near-null modes of
J^T.  Restricting it to deficits beyond the tolerance band (sigma < -tol, -2 tol) did
not help; neither did the velocity solve's compliance (``compliance``: the total
multiplier regularised, (A + eps I) lam^{n+1} = A lam^n + rhs, Bodin et al. 2012,
Sec. 4): eps lam stays below the solve tolerance up to compliance ~ 1e-3, and at
1e-2 it removes most of the checkerboard (per-particle 16 %) but costs ten times the
Gauss-Newton iterations.  :mod:`consph.analysis.pressure_filter` reports the pressure the fluid
feels (null mode removed).

Drift.  The velocity projection makes J v'' = 0 only to its tolerance (VEL_FRACTION tol), so on
active rows sigma drifts from step to step until it passes tol somewhere, and then a Gauss-Newton
position QP must bring every active row within CG_FRACTION tol: on a still column such rare
solves cost 500 - 11 000 products (N = 1e4 - 1e5), a walk through a degenerate active set (the
exact solution has zero multipliers at some 12 % of the interior rows).  The velocity QP
therefore also drives back a compression beyond DRIFT_BAND = 0.5 tol within one step,
(J v'')_j <= -DRIFT_GAIN (sigma_j - tol / 2) / dt (a deadband Baumgarte stabilisation, as the
constraint-violation term of Bodin et al. 2012's SPOOK).  Measured at tol 1e-3 (one thread,
products per step pos + vel, without -> with): still column N = 1e4, 150 steps from rest,
52.4 + 36.9 -> 0.2 + 72.2 (position solves on 14 steps -> none after the first); N = 1e5, 45
steps, 163 + 50 -> 51 + 107; hydrostatic tank 1.0 + 4.5 -> 0.0 + 4.2, E_kin / E_pot 7.5e-7 ->
2.0e-7; perturbed tank 3.7 + 7.7 -> 0.2 + 3.9, E_kin / E_pot 2.9e-6 -> 3.5e-7; the dam break
unchanged (N = 40 50.3 -> 50.4, N = 80 93.6 -> 94.0; fronts 7.7 -> 6.7 %, 9.8 -> 9.6 %).
Without the deadband (the whole compression, gains 0.2 - 1) the velocity QP chases the rough
sigma of disordered particles: 250 - 465 velocity products per step on the 1e4 column (measured
before the max-norm proportioning of consph.schemes.constrained.solvers).

The proximal term (``proximal`` eps_p, default 3e-4 of mean(diag A)): the velocity solve
regularises its increment, (A + eps_p I) dlam = rhs, i.e. it minimises
1/2 dlam A dlam - rhs dlam + eps_p/2 |dlam|^2 over the step: one proximal-point iteration
(Rockafellar 1976) per time step, warm-started from lam^n, so over steps lam converges to
the unregularised multipliers on every mode with eigenvalue a >> eps_p, while the near-null
modes of J^T (a << eps_p, patterns of lam that exert almost no force) keep what lam^n had
instead of being chased; and the unilateral QP becomes strictly convex, so its solution, and
hence the active set, is unique.  On disordered particles those modes are many (a still
column, N = 1e4, after 120 steps: 141 eigenvalues of the Jacobi-scaled A below 1e-3 on the
active rows, the smallest 1e-5, against a largest of 3.2).  Measured (one thread), eps_p
1e-3 / 1e-4 / 0: the still column (N = 1e4, steps 75-150, before the guarded MPRGP step of
consph.schemes.constrained.solvers) 53 / 282 / 592 products per step; eps_p 1e-3 / 3e-4 / 1e-4 / 0: the
``hydrostatic`` tank to T = 50 41 / 47 / 58 / 75 (the last before the MPRGP step) with the
same pressure errors (filtered RMS 0.77 / 0.78 / 0.86 / 0.88 %, floor row 1.9 / 2.0 / 2.2 /
1.8 %); the dam break (N = 40, 80), its impact (N = 40) and Taylor-Green (Re = 100) cost the
same.  The price of 1e-3: the perturbed tank (``still-water-perturbed``, T = 50) keeps
E_kin / E_pot = 2.4e-6 - 6.4e-6 (three runs) against 6.7e-7 at 3e-4, 4.0e-7 at 1e-4 and
4.4e-7 at 0 (WCSPH 3.7e-6): one proximal iteration per step converges the multipliers, and
damps the disturbance, more slowly.  At 1e-4 the shifted Taylor-Green vortex of
tests/test_hard_cases.py (N = 16, t = 0.5) paired two particles (nearest-neighbour 1st
percentile 0.015 dx; 0.20 - 0.42 dx at 0, 1e-5, 3e-4, 1e-3): that measure is chaotic.
Hence the default 3e-4.  Regularising the total
instead (the ``compliance``, as in SPOOK) moves the work into the position solve (still
column: 1217 position products per step at 1e-2); regularising the Gauss-Newton position
solves as well gains nothing (Levenberg-Marquardt: more outer iterations, and at 1e-2 the
solve fails at step 1).

The periodic mean mode.  (J^T 1)_i = sum_j grad_i sigma_j = 2 grad C_i, twice the gradient
of the kernel sum (V = m / rho0; tests/test_shifting.py): zero on a lattice, so there the
mean of sigma is out of reach and removing it is exact, but not on disordered particles,
where the mean density then drifts (Taylor-Green, cubic spline, N = 20: mean sigma +8.5 %
by t = 0.2, particles pairing).  A uniform position multiplier moves the particles along
-M^-1 J^T 1, the direction of particle shifting; near a lattice the mean density is of
second order in the disorder, so a first-order correction of it needs displacements as
large as the disorder itself.  Tried and measured, not kept: (i) the full solve with a
compliance (A + eps I) dlam = sigma, converged on the reachable part sigma - eps dlam
<= tol: the Gauss-Newton iterations stall on the weakly reachable components (Wendland
C2 Taylor-Green, N = 30: RunFailed at steps 5 - 10 for eps / mean diag A = 1e-3 .. 1e-1;
at 1e-2 the cubic-spline drift above fell to 8.6e-4 but the decay-rate error rose from
43 % to 360 %); (ii) a Galerkin step on the mean mode after the projected solve: the
displacement it needs is 0.1 - 0.6 dx from the first step on, and with it allowed the
solve fails at step 1.  What controls the mean here is shifting (scene term Shifting,
stage 3b): the cubic-spline drift above fell to 2.0 % (A = 2) and 0.4 % (A = 6, global),
and to a third on the Wendland C2 vortex (tests/test_hard_cases.py).
On a lattice lam carries a checkerboard component, a null vector of J^T that exerts
no force, so per-particle pressures are noisy.

Preconditioning (``precond``): the equality solves use Jacobi-PCG, or the additive Schwarz
preconditioner of :mod:`consph.schemes.constrained.schwarz` ("schwarz"; "auto", the default, builds it at the
step's first solve that Jacobi has not finished in SCHWARZ_AFTER iterations).  The unilateral
solves stay Jacobi-scaled MPRGP.

References: those of :mod:`consph.schemes.constrained.integrator` (Ellero et al. 2007; Bodin et al. 2012;
Andersen 1983; Adami et al. 2012; Lind et al. 2012), and Rockafellar, R.T. (1976), Monotone
operators and the proximal point algorithm, SIAM J. Control Optim. 14, 877-898.
"""
import time

import numpy as np
from numba import njit, prange

from consph.schemes.constrained.constraints import density, j_pairs, j_u, minv_jt_pairs
from consph.errors import RunFailed
from consph.schemes.constrained.precond import active_set_qp
from consph.schemes.constrained.precond import pcg as amg_pcg
from consph.schemes.constrained.schwarz import Schwarz
from consph.schemes.constrained.solvers import EPS_REL, Operator, cg, mprgp, osqp_solve

OSQP_MAX_N = 100        # "auto": OSQP (explicit A) up to this many fluid particles, MPRGP above
                        # (dam break, 800 fluid: OSQP 0.35 s per step, MPRGP 0.035 s)
CG_FRACTION = 0.25      # inner position solves stop at max |linear residual| <= CG_FRACTION * tol
ACTIVE_REL = 1e-8       # a multiplier counts as active above ACTIVE_REL x the largest
VEL_FRACTION = 0.1
DRIFT_GAIN = 1.0        # unilateral velocity solve: the fraction of a compression beyond DRIFT_BAND tol
DRIFT_BAND = 0.5        # that the next step removes (see the module docstring); 0 gain: J v'' <= 0 there
SCHWARZ_AFTER = 20      # precond "auto": Jacobi-PCG iterations of a solve before the Schwarz preconditioner
                        # is built (its setup costs about 12 products on the cubic-spline box, N = 1e4)


@njit(cache=True, parallel=True)
def _displace(nf, coef, mjt, x, dr, lo, length, periodic):
    """r_i += dr_i with dr_i = -coef (M^-1 J^T dlam)_i = sum_j Omega_ij dlam_j; wrap periodic axes."""
    dim = x.shape[1]
    for i in prange(nf):
        for d in range(dim):
            e = -coef * mjt[i, d]
            dr[i, d] += e
            x[i, d] += e
            if periodic[d]:
                x[i, d] = lo[d] + (x[i, d] - lo[d]) % length[d]


@njit(cache=True, parallel=True)
def _kick(nf, a, dr, out):
    """out += a dr on fluid rows."""
    for i in prange(nf):
        for d in range(out.shape[1]):
            out[i, d] += a * dr[i, d]


class Projections:
    """Stage 4 of :class:`consph.schemes.constrained.integrator.Constrained`: the position and velocity
    projections (a mixin: it reads and writes the integrator's state)."""

    def _residual(self, sigma, total=None):
        """Constraint violation: max |sigma| on equality rows (mean removed in fully periodic
        scenes); on unilateral rows max sigma^+ and, where the position multiplier ``total``
        (lam^n + dlam) is active, |sigma_j| (complementarity)."""
        if self.unilateral:
            uni = self._lo == 0.0
            r = float(np.abs(sigma[~uni]).max()) if (~uni).any() else 0.0
            r = max(r, float(sigma[uni].max()) if uni.any() else 0.0, 0.0)
            if total is not None and total.max() > 0.0:
                act = uni & (total > ACTIVE_REL * total.max())   # below it: zero to the QP's precision
                if act.any():
                    r = max(r, float(np.abs(sigma[act]).max()))
            return r
        if self.project:
            return float(np.abs(sigma - sigma.mean()).max())
        return float(np.abs(sigma).max())

    def _operator(self, nl, coef, eps_rel=EPS_REL):
        s = self.scene
        return Operator(self.nf, s.kernel, s.h, s.dim, nl, self.m, self.rho0, coef, self.project, nc=self.nc,
                        eps_rel=eps_rel)

    def _qp(self, op, r, x0, tol):
        """Bound-constrained QP min 1/2 x A x - s x, x >= lo, s = r + A x0, from x0: (x - x0, iterations).

        In the increment d = x - x0 it reads min 1/2 d A d - r d, d >= lo - x0, which MPRGP
        solves from d = 0 without the two products of A x0 and of the first gradient.
        """
        solver = self.params.qp_solver
        if solver == "auto":
            solver = "osqp" if self.nc <= OSQP_MAX_N else "mprgp"
        self.stats["qp_solver"] = solver
        if solver == "osqp":
            nl = self.neighbours.nl
            from consph.schemes.constrained.constraints import jacobian
            J = jacobian(self.nf, self.scene.kernel, self.scene.h, nl, self.m, self.rho0, self.scene.dim, self.nc)
            sol, info = osqp_solve(op.explicit(J), r + op.matvec(x0), x0=x0, eps=min(1e-10, 1e-3 * tol), lo=self._lo)
            return sol - x0, int(info.iter)
        if self._amg is not None:
            x = x0.copy()
            it, _ = active_set_qp(op, r + op.matvec(x0), x, self._lo, tol, self.params.cg_max_iter, self._amg_for(op),
                                  mprgp, self._mprgp_cache)
            return x - x0, it
        # Jacobi-scaled MPRGP also with precond="schwarz": Schwarz in face (z = R_F M^-1 R_F g in the
        # conjugate-gradient steps) was measured slower on the still column (N = 1e4, a velocity QP:
        # 53 products against 37; 60 with blocks of the warm start's free rows only)
        d = np.zeros(self.nc)
        it, _ = mprgp(op, r, d, tol, self.params.cg_max_iter, cache=self._mprgp_cache, lo=self._lo - x0,
                      power=self._power)
        return d, it

    def _amg_for(self, op):
        return self._amg.get(op, self.scene, self.neighbours.nl, self.m, self.rho0)

    def _cg(self, op, b, x, tol):
        """Equality solve op x = b in place; iterations (AMG-PCG, or the jitted PCG: Jacobi or Schwarz).

        precond "auto": Jacobi for the first SCHWARZ_AFTER iterations of a solve; one still
        unconverged then builds the step's Schwarz preconditioner and continues from its iterate.
        """
        if self._amg is not None:
            it, _ = amg_pcg(op.matvec, np.array(b, dtype=np.float64), x, tol, self.params.cg_max_iter,
                            self._amg_for(op).apply, project=self.project)
            self._amg.note(it)
            return it
        prec, maxit = self.params.precond, self.params.cg_max_iter
        if prec == "jacobi" or self._sw is not None:
            it, _ = cg(op, b, x, tol, maxit, self._sw)
            return it
        it, res = (0, np.inf) if prec == "schwarz" else cg(op, b, x, tol, min(SCHWARZ_AFTER, maxit))
        if res <= tol or it >= maxit:
            return it
        # the step's Schwarz preconditioner, built at its first hard solve and kept for the rest of the
        # step (the Gauss-Newton iterations and the velocity solve): measured on the periodic box
        # (N = 1e4), one kept from the previous step needs 1.6x the iterations
        self._sw = Schwarz(op, self.x, self.scene.dx, self.scene.box)
        it2, _ = cg(op, b, x, tol, maxit - it, self._sw)
        return it + it2

    def solve(self, dt):
        """Stage 4 (see the module docstring): position projection, then velocity projection."""
        t0 = time.perf_counter()
        prm, nf, nc = self.params, self.nf, self.nc
        self._sw = None                                # the step's Schwarz preconditioner, when built
        res0, res, k, its = self._project_positions(dt)
        if prm.velocity == "rattle":
            # positions were projected without a velocity kick (post-stabilisation): RATTLE's kick
            # (1/dt) sum_j Omega_ij dlam_j lies in the range of M^-1 J^T, which the velocity projection
            # removes exactly, and a kinematic correction must not become pressure
            vel_its = self._project_velocity(dt, self.rho[:nc] / self.rho0 - 1.0)
        else:
            # the seed: v' = v^{n+1} + (2/dt) sum_j Omega_ij lam_j, and lam^{n+1} = lam^n + dlam
            _kick(nf, 2.0 / dt, self._dr, self.v)
            _kick(nf, 2.0 / (dt * dt), self._dr, self.f)
            self.lam[:nc] += self._dlam
            vel_its = 0
        active = int(np.count_nonzero(self.lam[:nc] > 0.0)) if self.unilateral else 0
        el = time.perf_counter() - t0
        self.last = dict(step=self.n_steps + 1, t=self.t + dt, dt=dt, residual_before=res0, residual_after=res,
                         gn_iters=k, cg_iters=its, vel_iters=vel_its, active=active, solve_s=el)
        st = self.stats
        st["gn_iters"] += k
        st["cg_iters"] += its
        st["vel_iters"] += vel_its
        st["solve_s"] += el
        st["max_residual"] = max(st["max_residual"], res)

    def _project_positions(self, dt):
        """Gauss-Newton: A dlam = sigma(r), r += sum_j Omega_ij dlam_j until max |sigma| <= tol.

        A = (dt^2/2) J M^-1 J^T with J at the current iterate (symmetric positive
        semi-definite).  dlam is a one-off position correction (it is not added to lam:
        a kinematic density error, such as a sheared lattice's, must not become
        pressure).  Unilateral: the total lam^n + dlam >= 0 with sigma(r') <= 0.
        Returns (residual before, residual after, iterations, inner iterations).
        """
        s, prm, nf, nc = self.scene, self.params, self.nf, self.nc
        b = s.box
        coef = 0.5 * dt * dt
        lam = self.lam[:nc]
        self._dr[:] = 0.0
        self._dlam[:] = 0.0
        res0, k, its = None, 0, 0
        tol_in = CG_FRACTION * prm.tol
        while True:
            nl = self.neighbours.update(self.x)
            density(nc, s.kernel, s.h, nl, self.m, s.dim, self.rho[:nc])
            sigma = self.rho[:nc] / self.rho0 - 1.0
            if k == 0 and self.unilateral and prm.surface_deficit is not None:
                # surface rows (kernel deficit) and walls: unilateral; the fluid inside: equality
                self._lo[:nf] = np.where(sigma[:nf] < -prm.surface_deficit, 0.0, -np.inf)
                self._lo[nf:] = 0.0
            res = self._residual(sigma, None if k == 0 else lam + self._dlam)
            res0 = res if res0 is None else res0
            if res <= prm.tol:
                return res0, res, k, its
            if k == prm.max_iter:
                raise RunFailed("constraint solve", self.n_steps + 1, self.t + dt, int(np.argmax(np.abs(sigma))),
                                f"max residual {res:.3g} > tol {prm.tol:g} after {k} Gauss-Newton iterations "
                                f"({its} inner iterations)", "raise max_iter, loosen tol or reduce cfl")
            op = self._operator(nl, coef)
            if self.unilateral:
                # the total position multiplier lam + dlam + d >= 0: min 1/2 d A d - sigma d
                d, it = self._qp(op, sigma, lam + self._dlam, tol_in)
                its += it
            else:
                d = self._dlam_prev.copy() if (k == 0 and prm.warm_start) else np.zeros(nc)
                its += self._cg(op, sigma, d, tol_in)
            if k == 0:
                self._dlam_prev[:] = d
            self._dlam += d
            # r' = r^{n+1} + sum_j Omega_ij dlam_j, Omega_ij = -(dt^2/(2 m_i)) grad_i sigma_j
            minv_jt_pairs(nf, nc, op.gptr, op.gidx, op.gvec, self.m, d, self._tmp)
            _displace(nf, coef, self._tmp, self.x, self._dr, b.lo, b.length, b.periodic)
            k += 1

    def _project_velocity(self, dt, sigma):
        """Velocity projection: J v'' = 0 by v'' = v' - dt M^-1 J^T dlam; lam^{n+1} = lam^n + dlam.

        The predictor and corrector applied lam^n for the whole step (dt/2 each), so the
        increment dlam replaces lam^n by lam^{n+1} over the whole step: the seed's factor,
        v' = v + (2/dt) Omega lam = v - dt M^-1 J^T lam.  (Taking dt/2, RATTLE's end-of-step
        half, makes a pressure error e return as -e the next step: measured on a still
        column, the error never decays.)  Solved as A dlam = (dt/2) J v' with
        A = (dt^2/2) J M^-1 J^T; J v includes the wall velocities (moving walls).
        Unilateral (free surface): the total lam^{n+1} >= 0, (J v'')_j <= -c_j/dt with
        c_j = min(sigma_j, 0) + DRIFT_GAIN max(sigma_j - DRIFT_BAND tol, 0) (a surface particle
        may close its density deficit in one step, no faster; a compression beyond half the
        tolerance is driven back) and complementarity.  f^n is updated to carry lam^{n+1} for the next predictor.
        """
        s, prm, nf, nc = self.scene, self.params, self.nf, self.nc
        nl = self.neighbours.nl
        coef = 0.5 * dt * dt
        jv = np.empty(nc)
        # (A + (eps_c + eps_p) I) dlam = rhs - eps_c lam^n: compliance eps_c on the total (Bodin et al.
        # 2012, Sec. 4), proximal eps_p on the increment (Rockafellar 1976; see the module docstring)
        eps_rel = prm.compliance + prm.proximal
        if self.unilateral:
            op = self._operator(nl, coef, eps_rel)
            j_pairs(nc, nf, op.gptr, op.gidx, op.gvec, self.m, self.v, jv)      # J v from the pair gradients
        else:
            j_u(nc, s.kernel.kid, s.h, s.kernel.support, s.dim, nl.offsets, nl.indices, nl.rij, nl.dist,
                self.m, self.rho0, self.v, jv)
            if 0.5 * dt * np.abs(jv).max() <= VEL_FRACTION * prm.tol:
                return 0                               # already divergence-free to tolerance: no operator
            op = self._operator(nl, coef, eps_rel)
        rhs = 0.5 * dt * jv
        eps_c = op.eps * prm.compliance / eps_rel if op.eps > 0.0 else 0.0
        if self.unilateral:
            x0 = self.lam[:nc]
            # (J v'')_j <= -c_j / dt: a surface deficit may close in one step, a compression beyond
            # DRIFT_BAND tol is driven back (equality rows: J v'' = 0)
            c = np.minimum(sigma, 0.0) + DRIFT_GAIN * np.maximum(sigma - DRIFT_BAND * prm.tol, 0.0)
            gap = np.where(self._lo == 0.0, c, 0.0)
            # the total lam^n + x >= 0: min 1/2 x A x - (rhs + gap / 2 - eps_c lam^n) x
            x, it = self._qp(op, rhs + 0.5 * gap - eps_c * x0, x0, VEL_FRACTION * prm.tol)
            x = np.maximum(x0 + x, self._lo) - x0      # the increment form rounds at the bound: lam >= 0 exactly
        else:
            # cold start: warm-starting from the previous step's increment doubled the iterations
            # (periodic box, N = 1e4: 64 against 32 per step)
            x = np.zeros(nc)
            b = rhs - eps_c * self.lam[:nc] if eps_c > 0.0 else rhs
            it = self._cg(op, b, x, VEL_FRACTION * prm.tol)
        minv_jt_pairs(nf, nc, op.gptr, op.gidx, op.gvec, self.m, x, self._tmp)      # M^-1 J^T dlam
        self.v[:nf] -= dt * self._tmp
        self.f -= self._tmp
        self.lam[:nc] += x
        return it
