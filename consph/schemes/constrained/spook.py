"""The constrained scheme with SPOOK's one velocity-level solve per step (formulation "spook").

Bodin, Lacoursiere & Servin (2012) step constrained fluids with SPOOK (Lacoursiere 2007): the
density constraints sigma_j = rho_j / rho0 - 1 are made compliant, with a compliance eps and a
relaxation time tau, and one linear(ised) solve per step gives the multipliers; the positions
follow from the new velocities (symplectic Euler, first order in time).  One step:

1. constraints at r^n: neighbour lists, summation density, sigma^n.  Guard: a step whose summation
   density has max sigma > guard (0.08) first projects the positions to guard / 2.  The fluid rows'
   sigma^n is then replaced by its linear-MLS fit (consph.sph.mls; the density reinitialisation of
   Colagrossi & Landrini 2003, Sec. 2.4, applied to the constraint's target)
2. RATES       f^n = f(r^n, v^n; lam^n); with spook_walls = "extrapolated" (default) the wall
               multipliers first from the fluid's pressure (Adami et al. 2012, Eq. 27)
3. free velocity v* = v^n + dt f^n
4. SOLVE       (A + 2 Y eps I) dlam = (dt/2) J (v* - Y v^n) + 2 Y sigma^n - 2 Y eps lam^n,
               A = (dt^2/2) J M^-1 J^T, Y = 1 / (1 + 4 tau / dt); v^{n+1} = v* - dt M^-1 J^T dlam,
               lam^{n+1} = lam^n + dlam (lam^n is the warm start); unilateral rows lam^{n+1} >= 0;
               the solve stops at a residual whose pressure error is p_tol rho0 u_ref^2 (1e-3)
5. positions   r^{n+1} = r^n + dt v^{n+1}  (5b: the scene's shifting, if declared)

The compliance is given as an equivalent sound speed, eps = 1 / (m c_eq^2) with c_eq =
spook_c_factor u_ref: at rest lam = sigma / eps, a linear EOS p = rho0 c_eq^2 sigma on every
mode, the near-null ones of A included (there lam ~ rhs / eps).  The pressure of a multiplier is
p = lam rho^2 / (rho0 m), the SPH pressure whose force equals the constraint force (the compliant
constraint is compressed by sigma ~ (u / c_eq)^2).  The fit matters because the particle-scale
part of the summation density lies mostly in A's near-null band, where lam = sigma / eps would
show it as pressure noise while exerting no force; J v has no component in A's null space, so
with a smooth sigma the multipliers carry none.  tau = spook_tau dt.  Against the ``projection``
formulation: no position projection (the relaxation term 2 Y sigma replaces it), one solve
instead of two, a physical compliance instead of 1e-6 of diag A, the multipliers warm-started
from lam^n, walls from the fluid, and a first-order integrator.  Measurements:
docs/decisions.md, 'SPOOK formulation'.

References
----------
- Bodin, K., Lacoursiere, C. & Servin, M. (2012), Constraint fluids, IEEE TVCG 18(3), 516-526
  (Eq. 9-10: the SPOOK stepper with the compliance and the relaxation).
- Adami, S., Hu, X.Y. & Adams, N.A. (2012), J. Comput. Phys. 231, 7057-7075.
- Colagrossi, A. & Landrini, M. (2003), Numerical simulation of interfacial flows by smoothed particle
  hydrodynamics, J. Comput. Phys. 191, 448-475 (Sec. 2.4: the MLS density reinitialisation).
- Lacoursiere, C. (2007), Ghosts and machines: regularized variational methods for interactive
  simulations of multibodies with dry frictional contacts, PhD thesis, Umea University.
"""

import numpy as np

from consph.schemes.constrained.base import Constrained
from consph.schemes.constrained.constraints import j_u
from consph.schemes.integrate import advance
from consph.sph.boundaries import wall_pressure
from consph.sph.mls import mls_linear
from consph.sph.rates import ramp_body
from consph.schemes.base import check_dt
from consph import jitclock


class Spook(Constrained):
    """The ``spook`` formulation (module docstring); the base's state, outputs and checkpoints."""

    # fixed values of retired settings (docs/decisions.md, 'One compliant, relaxed velocity-level solve per step')
    guard = 0.08            # a step starting with max sigma above it first projects the positions to guard / 2
    p_tol = 1e-3            # the solve's pressure error, in rho0 u_ref^2

    def compression_bound(self):
        """max <= guard: a step that starts beyond it first projects the positions to guard / 2."""
        return dict(max=self.guard)

    def __init__(self, scene, params):
        super().__init__(scene, params)
        self._solve_built = True           # the last solve built its operator (the next builds it first)

    def c_eq(self):
        """The compliance's equivalent sound speed c_eq = spook_c_factor u_ref (m/s)."""
        return self.params.spook_c_factor * self.scene.u_ref

    def compliance(self):
        """eps = 1 / (m c_eq^2) (1/J), m the constraint rows' mean mass."""
        return 1.0 / (float(self.m[:self.nc].mean()) * self.c_eq() ** 2)

    def lam_of_p(self, p, rows):
        """lam = p m rho0 / rho^2: the constraint force -(lam_a m_b / m_a + lam_b) / rho0 grad_a W_ab is the SPH pressure
        force -m_b (p_a / rho_a^2 + p_b / rho_b^2) grad_a W_ab exactly (a compliant constraint is compressed by
        sigma ~ (u / c_eq)^2; projection's p = lam rho0 / m takes rho = rho0, within its tolerance)."""
        return p * self.m[rows] * self.rho0 / self.rho[rows] ** 2

    def p_of_lam(self, lam, rows):
        """p = lam rho^2 / (rho0 m), the inverse of lam_of_p."""
        return lam * self.rho[rows] ** 2 / (self.rho0 * self.m[rows])

    def constraint_rows(self, n, nf):
        """Constrained.constraint_rows; with spook_walls = "extrapolated" the fluid rows alone."""
        return nf if self.params.spook_walls == "extrapolated" else super().constraint_rows(n, nf)

    def _wall_multipliers(self, nl):
        """spook_walls = "extrapolated": lam_w = lam_of_p(max(p_w, 0)), p_w the wall pressure extrapolated from the
        fluid's p = p_of_lam(lam) (Adami et al. 2012, Eq. 27, with the body force), rho_w from p_w by the EOS."""
        nf = self.nf
        p = self.p
        p[:nf] = self.p_of_lam(self.lam[:nf], slice(0, nf))
        wall_pressure(nf, self.space, nl, self.x, self.v, self.rho, p, self.terms.body,
                      self.wall_acc)
        # the wall density of that pressure by the compliance's EOS, p = rho0 c_eq^2 sigma (as WCSPH's walls, Adami Eq. 28)
        pw = np.maximum(p[nf:], 0.0)
        c = self.c_eq()
        self.rho[nf:] = self.rho0 * (1.0 + pw / (self.rho0 * c * c))
        self.lam[nf:] = self.lam_of_p(pw, slice(nf, None))

    def _sigma_fit(self, nl, sigma):
        """sigma[:nf] <- the linear-MLS fit of sigma over the fluid and the active wall rows, in place."""
        s, nf, nc = self.scene, self.nf, self.nc
        full = np.zeros(self.x.shape[0])
        full[:nc] = sigma
        sample = np.ones(full.shape[0], dtype=np.bool_)
        sample[nf:] = False
        sample[nf:nc] = self.lam[nf:nc] > 0.0
        mls_linear(nf, s.kernel, s.h, s.dim, nl, full, sample, sigma[:nf])

    def step(self, dt):
        """Advance by ``dt`` (s); returns max |rho/rho0 - 1| over fluid (at r^n)."""
        check_dt(dt)
        s, b, prm, nf, nc = self.scene, self.scene.box, self.params, self.nf, self.nc
        # 1. the constraints at r^n: sigma^n = rho(r^n) / rho0 - 1 (summation density, Ellero et al. 2007, Eq. 20)
        nl = self.neighbour_lists()
        self.solver.summation_density(nl, self.rho)
        sigma = self.rho[:nc] / self.rho0 - 1.0
        # the rows by place (free surface, surface_rows = "place": Constrained.rows_by_place); sigma less their target
        self.rows_by_place(sigma)
        sigma -= self.solver.target
        guard = None
        if self.solver.residual(sigma) > self.guard:
            # guard, on the summation density itself: the position projection of the projection formulation, to
            # half the bound
            self.solver.begin(self.x, self.n_steps + 1, self.t + dt)
            guard = self.solver.project_positions(dt, self.x, self.rho, self.lam, self.neighbours, self.n_steps + 1,
                                                  self.t, tol=0.5 * self.guard)
            nl = self.neighbours.nl
            sigma = self.rho[:nc] / self.rho0 - 1.0 - self.solver.target
        # the fluid rows' sigma^n by its linear-MLS fit (consph.sph.mls): no particle-scale (near-null) content
        self._sigma_fit(nl, sigma)
        # 2. RATES: f^n = f(r^n, v^n; lam^n), the body force at t^n (spook_walls = "extrapolated": the wall
        #    multipliers from the fluid's pressure first)
        ramp_body(s, self.terms.body, self.t)
        if self.walls and nc == nf and prm.spook_walls == "extrapolated":
            self._wall_multipliers(nl)
        self.rates(self.f)
        # 3. free velocity v* = v^n + dt f^n (v^n kept for the relaxation term)
        self._tmp[:] = self.v[:nf]
        self.v[:nf] += dt * self.f
        # 4. SOLVE (Bodin et al. 2012, Eq. 9-10): (A + 2 Y eps) dlam = (dt/2) J (v* - Y v^n) + 2 Y (sigma - eps lam^n);
        #    v^{n+1} = v* - dt M^-1 J^T dlam, lam^{n+1} = lam^n + dlam, f^n carries lam^{n+1}
        self.solve(dt, self._tmp, sigma, nl, self.compliance(), prm.spook_tau, self.n_steps + 1, self.t + dt, guard)
        # 5. positions: r^{n+1} = r^n + dt v^{n+1} (moving walls with their velocity)
        advance(nf, dt, self.x, self.v, self.kind, b.lo, b.length, b.periodic)
        # 5b. the bodies at t^{n+1}, optional particle shifting on r^{n+1}, the clock (Constrained.end_step)
        self.end_step(dt)
        return self.check()

    def solve(self, dt, vn, sigma, nl, eps, d, step, t, guard=None):
        """SPOOK's velocity-level solve (Bodin, Lacoursiere & Servin 2012, Eq. 9 and 10).

        The paper's system [M, -G^T; G, Sigma] [v^{n+1}; lam_p] = [M v^n + h f; -(4/h) Y g + Y G v^n],
        Sigma = 4 eps / (h^2 (1 + 4 d)), Y = 1 / (1 + 4 d), d = tau / h, with the impulse lam_p =
        -dt lam^{n+1} and v^{n+1} = v* - dt M^-1 J^T dlam (v* = v^n + dt f^n carries lam^n), reads
        in the increment dlam = lam^{n+1} - lam^n, A = (dt^2/2) J M^-1 J^T:

            (A + 2 Y eps I) dlam = (dt/2) J (v* - Y v^n) + 2 Y sigma^n - 2 Y eps lam^n.

        ``self.v`` (N, dim) holds v* on fluid rows and the wall velocities; ``vn`` (nf, dim) is v^n;
        ``sigma`` (nc,) is sigma(r^n), ``nl`` the lists at r^n; ``eps`` (1/J) the compliance; ``guard``
        the guard projection's (residual before, after, iterations, inner iterations) or None.
        Unilateral rows: the total lam^{n+1} >= 0 (a bound-constrained QP, MPRGP or OSQP).  Updates v
        (to v^{n+1}), f (to carry lam^{n+1}) and lam in place; returns the step's record.
        """
        t0 = jitclock.now()
        sv, nf, nc = self.solver, self.nf, self.nc
        v, lam = self.v, self.lam
        sv.begin(self.x, step, t)
        coef = 0.5 * dt * dt
        y = 1.0 / (1.0 + 4.0 * d)
        w = v.copy()                               # v* - Y v^n on fluid rows, (1 - Y) v_wall on wall rows
        w[:nf] -= y * vn
        w[nf:] *= 1.0 - y
        jw = np.empty(nc)
        s = self.scene
        op = None
        if self._solve_built:
            # J w from the operator's pass (the last step needed an operator: this one likely does too)
            op = sv.operator(nl, coef, 0.0, eps=2.0 * y * eps, ju=(w, jw))
        else:
            j_u(nc, s.kernel, s.h, nl, self.m, self.rho0, w, jw)
        rhs = 0.5 * dt * jw + 2.0 * y * (sigma - eps * lam[:nc])
        # the max residual whose pressure error rho0 c_eq^2 |r| / (2 Y) is p_tol rho0 u_ref^2
        tol = 2.0 * y * self.p_tol / self.params.spook_c_factor ** 2
        it = 0
        self._solve_built = bool(np.abs(rhs).max() > tol)
        if self._solve_built:
            # (else dlam = 0 meets the solve's stopping test, a steady or parallel flow: no operator needed)
            if op is None:
                op = sv.operator(nl, coef, 0.0, eps=2.0 * y * eps)
            if sv.unilateral:
                x, it = sv.qp(op, rhs, lam[:nc], tol)
                x = np.maximum(lam[:nc] + x, sv.lo) - lam[:nc]     # lam >= 0 exactly at the bound
            else:
                x = np.zeros(nc)                                    # lam^n is the warm start: dlam = 0
                it = sv.cg(op, rhs, x, tol)
            sv.apply(dt, op, x, v, self.f, lam)
        res = sv.residual(sigma)
        res0, _, k, its = guard if guard is not None else (res, res, 0, 0)
        sv.stats["guards"] = sv.stats.get("guards", 0) + (guard is not None)
        return sv.record(step, t, dt, res0, res, k, its, it, lam, t0)

    def resolved(self):
        """Constrained.resolved, and the compliance's equivalent sound speed (m/s)."""
        return dict(super().resolved(), spook_c_eq=self.c_eq())
