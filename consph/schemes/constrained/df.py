"""The ``df`` formulation: a divergence solve and a density solve by relaxed Jacobi sweeps, DFSPH's structure.

Bender & Koschier (2015, 2017) step incompressible SPH with two pressure solves per step, each a few
relaxed Jacobi sweeps on the operator A = (dt^2/2) J M^-1 J^T of this family, stopped on the *mean*
error.  From lam = 0 (or a warm start), k sweeps with 0 < omega mu <= 2 leave a mode of D^-1 A with a
small eigenvalue mu at most k omega of its right-hand side, instead of the full rhs / mu a solve to a
max-norm tolerance delivers: the near-null checkerboard band of A stays quiet.  One step:

1. constraints at r^n: neighbour lists, summation density sigma^n = rho / rho0 - 1 (Ellero et al.
   2007, Eq. 20), the operator's pair gradients and D = diag(A) at the step's dt; rows with fewer
   neighbours than ``min_neighbours`` are left out of both solves (lam = 0; Bender & Koschier 2017,
   Sec. 4.2: too few neighbours for a density estimate)
2. DIVERGENCE  A lam_v = (dt/2) J v^n; v' = v^n - dt M^-1 J^T lam_v, so J v' = (2/dt) (rhs - A lam_v);
               sweeps from lam_v = lam_v^{n-1} / 2 until mean (dt J v')^+ <= 10 df_tol, at least one
               (Bender & Koschier 2017, Alg. 2)
3. RATES       f' = f(r^n, v') without any pressure: the declared non-pressure terms
4. free velocity v* = v' + dt f'
5. DENSITY     the predicted sigma^{n+1} = s - q A lam_d with
               symplectic (formulation ``df``): s = sigma^n + dt J v*, q = 2;
               trapezoidal (``df_trapezoidal``; PySPH's SISPH update): s = sigma^n + (dt/2) J (v' + v*), q = 1;
               A lam_d = s / q from lam_d = lam_d^{n-1} / 2 until mean sigma^{n+1 +} <= df_tol (free
               surface; mean |sigma^{n+1}| without one), at least two sweeps (Bender & Koschier 2017, Alg. 3);
               v^{n+1} = v* - dt M^-1 J^T lam_d
6. positions   symplectic: r^{n+1} = r^n + dt v^{n+1}; trapezoidal: r^{n+1} = r^n + (dt/2) (v' + v^{n+1})
               (6b: the scene's shifting, if declared)

In the seed's form (v' = v + (2/dt) sum_j Omega_ij lam_j, r' = r + sum_j Omega_ij lam_j, Omega_ij =
-(dt^2 / (2 m_i)) grad_i sigma_j): each solve's velocity change -dt M^-1 J^T lam is (2/dt) Omega lam
exactly.  The trapezoidal position update moves r by (dt/2) of that velocity change, Omega lam: the
seed's pair.  The symplectic update moves it by 2 Omega lam, the seed's form with the multiplier 2 lam
on the positions.  The divergence solve moves no position.

Free surface (the scene declares FreeSurface): every row is unilateral, lam >= 0 (a projected Jacobi
sweep), and only compression counts in the stopping test; with rows by place (``surface_rows``) only the surface
rows and walls are, the stopping test one-sided on those alone.  Without one (cavity, channels, Taylor-Green)
rows are equalities, with the mean removed where every axis is periodic.  Walls (``wall_rows``): with a free
surface the walls are unilateral constraint rows, as in ``projection``: each wall row's multiplier pushes the
fluid off with the wall's own pressure.  Wall rows whose diagonal is below 5 % of the fluid rows' median are
left out: a wall row at the edge of the fluid, reached by a few pairs, took multipliers 10^3-10^4 times the
fluid's in one Jacobi step and blew the dam break up.  Without wall rows (``wall_rows = False``, and always
without a free surface) a fluid row's density sums over its wall neighbours and its own multiplier pushes it off
the wall, once.  That is DFSPH's boundary term (1.0 p_i / rho_i^2 on Akinci et al. 2012's boundary particles in
SPlisHSPlasH 2.19), and a fluid row next to a wall then carries about twice the hydrostatic multiplier; the still
column sloshed (docs/decisions.md, 'df formulation').  Walls that are not rows report the pressure extrapolated
from the fluid (Adami et al. 2012, Eq. 27).  The reported pressure is that of lam = lam_v + lam_d, the step's
whole constraint impulse over dt.

``df_lps`` (:class:`DFLPS`) adds a compliance to both solves' operator, A + E with E = eps (I - S)^T W (I - S):
S the linear-MLS reproduction of lam, W = D / mean(D), eps = 1 / (m c_eq^2).  A linear lam (hydrostatics) is
untouched; the particle-scale part of lam, the near-null band of A that the sweeps otherwise fill, is compliant.

References
----------
- Bender, J. & Koschier, D. (2015), Divergence-free smoothed particle hydrodynamics, Proc. ACM
  SIGGRAPH / Eurographics SCA, 147-155.
- Bender, J. & Koschier, D. (2017), Divergence-free SPH for incompressible and viscous fluids, IEEE TVCG
  23(3), 1193-1206 (Alg. 1-3; Sec. 4.2, the neighbour count).
- Ellero, M., Serrano, M. & Espanol, P. (2007), J. Comput. Phys. 226, 1731-1752.
- Akinci, N., Ihmsen, M., Akinci, G., Solenthaler, B. & Teschner, M. (2012), Versatile rigid-fluid
  coupling for incompressible SPH, ACM TOG 31(4), 62.
- Adami, S., Hu, X.Y. & Adams, N.A. (2012), J. Comput. Phys. 231, 7057-7075.
- Becker, R. & Braack, M. (2001), A finite element pressure gradient stabilization for the Stokes equations
  based on local projections, Calcolo 38, 173-199 (``df_lps``: the local projection stabilisation).
- Dohrmann, C.R. & Bochev, P.B. (2004), A stabilized finite element method for the Stokes problem based on
  polynomial pressure projections, Int. J. Numer. Meth. Fluids 46, 183-201.
- Chow, P.L. et al. / Muta, A., Ramachandran, P. & Negi, P. (2020), An efficient, open source, iterative ISPH
  scheme, Comput. Phys. Commun. 255, 107283 (SISPH: the trapezoidal position update).
"""

import numpy as np
from numba import njit

from consph.schemes.constrained.base import Constrained
from consph.schemes.constrained.constraints import j_pairs, minv_jt_pairs
from consph.schemes.constrained.operator import _matvec
from consph.schemes.integrate import advance
from consph.sph.kernels import kernel_id, w_q
from consph.sph.neighbours import pair_delta
from consph.sph.rates import ramp_body
from consph.schemes.base import check_dt
from consph import jitclock

# the peer's neighbour count below which a row is left out (SPlisHSPlasH 2.19, DFSPH: 7 in 2D, 20 in 3D), for its
# support of two particle spacings; scaled to this scene's support by the volume ratio (``min_neighbours``)
PEER_MIN_NEIGHBOURS = {2: 7, 3: 20}
PEER_SUPPORT_DX = 2.0


@njit(cache=True)
def _residual(nc, nmove, gptr, gidx, gvec, m, coef, project, b, x, tmp, ax, r):
    """r = b - A x (nc,), A x = coef J M^-1 J^T x into ``ax`` (the operator's product, mean removed if ``project``)."""
    _matvec(nc, nmove, gptr, gidx, gvec, m, coef, 0.0, project, x, tmp, ax)
    for j in range(nc):
        r[j] = b[j] - ax[j]


@njit(cache=True)
def _mls_weights(nc, tag, h, offsets, indices, x, images, s_self, s_vals):
    """The linear-MLS reproduction operator S over the constraint rows (consph.sph.mls's fit, as a matrix):
    (S lam)_i = s_self[i] lam_i + sum_q s_vals[q] lam_{indices[q]} over row i's list (columns k >= nc: 0).
    S_ik = W_ik a_i . (1, (r_k - r_i) / h) with M_i a_i = e1, M_i the row's moment matrix; S lam = lam for a
    linear lam.  A row too thin for a linear fit takes the Shepard average."""
    nd = len(images)
    nb = nd + 1
    kid = kernel_id(tag)
    inv_h = 1.0 / h
    M = np.zeros((nb, nb))
    e1 = np.zeros(nb)
    phi = np.zeros(nb)
    for i in range(nc):
        xi0 = x[i, 0]
        xi1 = x[i, 1] if nd > 1 else 0.0
        xi2 = x[i, 2] if nd > 2 else 0.0
        M[:, :] = 0.0
        W0 = w_q(kid, 0.0, nd)
        M[0, 0] = W0
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            if k >= nc:
                continue
            r0, r1, r2, rsq = pair_delta(xi0, xi1, xi2, x, k, images)
            W = w_q(kid, np.sqrt(rsq) * inv_h, nd)
            phi[0] = 1.0
            phi[1] = -r0 * inv_h
            if nd > 1:
                phi[2] = -r1 * inv_h
            if nd > 2:
                phi[3] = -r2 * inv_h
            for a in range(nb):
                for b in range(nb):
                    M[a, b] += W * phi[a] * phi[b]
        e1[:] = 0.0
        e1[0] = 1.0
        shepard = True
        # a non-finite row (a NaN the step's state check names) takes the Shepard form: LAPACK refuses it
        if np.all(np.isfinite(M)) and abs(np.linalg.det(M)) > 1e-8 * M[0, 0] ** nb:
            a_i = np.linalg.solve(M, e1)
            shepard = False
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            if k >= nc:
                s_vals[q] = 0.0
                continue
            r0, r1, r2, rsq = pair_delta(xi0, xi1, xi2, x, k, images)
            W = w_q(kid, np.sqrt(rsq) * inv_h, nd)
            if shepard:
                s_vals[q] = W / M[0, 0]
            else:
                v = a_i[0] - a_i[1] * r0 * inv_h
                if nd > 1:
                    v -= a_i[2] * r1 * inv_h
                if nd > 2:
                    v -= a_i[3] * r2 * inv_h
                s_vals[q] = W * v
        s_self[i] = W0 / M[0, 0] if shepard else W0 * a_i[0]


@njit(cache=True)
def _lps_apply(nc, offsets, indices, s_self, s_vals, wgt, eps, x, y, out):
    """out += eps (I - S)^T W (I - S) x (nc,), ``y`` (nc,) scratch; W = diag(wgt)."""
    for i in range(nc):
        v = x[i] - s_self[i] * x[i]
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            if k < nc:
                v -= s_vals[q] * x[k]
        y[i] = wgt[i] * v
    for i in range(nc):
        out[i] += eps * (y[i] - s_self[i] * y[i])
    for i in range(nc):
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            if k < nc:
                out[k] -= eps * s_vals[q] * y[i]


@njit(cache=True)
def _lps_diag(nc, offsets, indices, s_self, s_vals, wgt, eps, diag):
    """diag += the diagonal of eps (I - S)^T W (I - S)."""
    for i in range(nc):
        diag[i] += eps * wgt[i] * (1.0 - s_self[i]) ** 2
    for i in range(nc):
        for q in range(offsets[i], offsets[i + 1]):
            k = indices[q]
            if k < nc:
                diag[k] += eps * wgt[i] * s_vals[q] ** 2


@njit(cache=True)
def _sweep(x, r, inv_d, lo, omega):
    """One relaxed Jacobi sweep x <- max(x + omega D^-1 r, lo) in place; rows with inv_d = 0 stay at 0."""
    for j in range(x.size):
        x[j] = max(x[j] + omega * r[j] * inv_d[j], lo[j]) if inv_d[j] > 0.0 else 0.0


@njit(cache=True)
def _mean_error(r, q, inv_d, lo):
    """The mean over the rows solved (inv_d > 0) of (q r)^+ (unilateral rows, lo = 0) or |q r| (lo = -inf)."""
    s = 0.0
    n = 0
    for j in range(r.size):
        if inv_d[j] > 0.0:
            e = q * r[j]
            s += max(e, 0.0) if lo[j] == 0.0 else abs(e)
            n += 1
    return s / max(n, 1)


class DF(Constrained):
    """The ``df`` formulation (module docstring); the base's state, outputs and checkpoints."""

    CARRIES_LAM = False       # RATES computes the non-pressure terms only: the solves find the whole multipliers
    STATE = Constrained.STATE + ("lam_div", "df_stats")
    ROWS = Constrained.ROWS + ("lam_div",)
    SCRATCH = Constrained.SCRATCH + ("_v0", "_b", "_r", "_ax", "_inv_d", "_lo", "_jv", "_rv", "_e", "_y")
    RECORD_COLUMNS = ("step", "t", "dt", "div_sweeps", "dens_sweeps", "div_error", "dens_error",
                      "sigma_mean", "compression_max", "solve_s")
    trapezoidal = False       # the position update: symplectic Euler (DFTrapezoidal: the trapezoidal rule)
    min_div_sweeps = 1        # Bender & Koschier 2017, Alg. 2: at least one divergence sweep
    min_dens_sweeps = 2       # Alg. 3: at least two density sweeps
    omega = 0.5               # the Jacobi relaxation (SPlisHSPlasH 2.19, TimeStepDFSPH.cpp)
    max_sweeps = 100          # each solve's sweep limit (SPlisHSPlasH 2.19's maxIterations, maxIterationsV)
    div_tol_factor = 10.0     # the divergence solve's tolerance, in df_tol (DFSPH's defaults 0.1 % and 0.01 %)
    min_neighbours_given = None   # None: the peer's count scaled to the support (resolve_min_neighbours)
    warm = 0.5               # the warm start: this fraction of each solve's last multipliers (Bender & Koschier 2017)
    lps_c_factor = None       # DFLPS: the LPS compliance's sound speed, in u_ref (None: no compliance)
    guard = 0.08              # a step starting with max sigma above it first projects the positions (spook's guard)
    power_every = 200         # steps between two estimates of lambda_max(D^-1 A) (and the first step)
    stable_margin = 1.8       # the sweeps' relaxation is min(omega, stable_margin / lambda_max): omega mu <= 2 on every
    # mode with a margin for the power iteration's estimate from below (dam break 3.3-5.5, Taylor-Green's Wendland 5.6)

    def __init__(self, scene, params):
        super().__init__(scene, params)
        nf, nc = self.nf, self.nc
        self.lam_div = np.zeros(nc)                 # lam_v of the last step (its warm start)
        self._v0 = np.zeros_like(self.v)            # v' (the trapezoidal update's start velocity)
        self._b, self._r, self._ax = np.zeros(nc), np.zeros(nc), np.zeros(nc)
        self._inv_d, self._lo = np.zeros(nc), np.zeros(nc)
        self._jv, self._rv = np.zeros(nc), np.zeros(nc)
        self._e, self._y = np.zeros(nc), np.zeros(nc)          # the LPS product's result and scratch
        self.min_neighbours = self.resolve_min_neighbours()
        self.df_stats = dict(div_sweeps=0, dens_sweeps=0, div_max=0, dens_max=0, unconverged=0, lambda_max=0.0,
                             left_out=0, guards=0)

    def compression_bound(self):
        """mean <= 10 df_tol: each density solve stops at a mean predicted compression <= df_tol, and the next step's
        summation density adds the linearisation's error (measured: docs/decisions.md, 'df formulation'); max <= guard:
        a step that starts beyond it first projects the positions."""
        return dict(mean=10.0 * self.params.df_tol, max=self.guard)

    wall_rows = True          # with a free surface the walls are unilateral constraint rows too, as projection's
    # (False: the fluid rows alone, DFSPH's boundary term)
    # (measured: docs/decisions.md, 'df formulation')
    wall_d_min = 0.05         # wall rows with D below this fraction of the fluid rows' median D are left out

    def constraint_rows(self, n, nf):
        """Constrained.constraint_rows (with a free surface the wall rows too), or the fluid rows alone."""
        return super().constraint_rows(n, nf) if self.wall_rows else nf

    def resolve_min_neighbours(self):
        """``min_neighbours_given``, or (None) the peer's count scaled by the support's volume in particle spacings:
        round(n_peer (support / (2 dx))^dim), n_peer 7 (2D) or 20 (3D)."""
        s = self.scene
        if self.min_neighbours_given is not None:
            return int(self.min_neighbours_given)
        ratio = s.kernel.support * s.h / (PEER_SUPPORT_DX * s.dx)
        return int(round(PEER_MIN_NEIGHBOURS[s.dim] * ratio ** s.dim))

    # ------------------------------------------------------------------ the step
    def step(self, dt):
        """Advance by ``dt`` (s); returns max |rho/rho0 - 1| over fluid (at r^n)."""
        check_dt(dt)
        s, b, prm, nf, nc = self.scene, self.scene.box, self.params, self.nf, self.nc
        t0 = jitclock.now()
        sv = self.solver
        # 1. the constraints at r^n: sigma^n (summation density), the operator A = (dt^2/2) J M^-1 J^T and D, with
        #    J v^n from the operator's pass; rows with too few neighbours left out
        nl = self.neighbour_lists()
        sv.summation_density(nl, self.rho)
        sigma = self.rho[:nc] / self.rho0 - 1.0
        # the rows by place (free surface, surface_rows = "place": Constrained.rows_by_place); sigma less their target
        self.rows_by_place(sigma)
        sigma -= sv.target
        sv.begin(self.x, self.n_steps + 1, self.t + dt)
        if sv.residual(sigma) > self.guard:
            # guard (spook's): a step starting beyond it first projects the positions to guard / 2, Gauss-Newton on the
            # summation density (the linearised solves below miss a large compression: Taylor-Green at cfl 0.25)
            sv.project_positions(dt, self.x, self.rho, self.lam, self.neighbours, self.n_steps + 1, self.t,
                                 tol=0.5 * self.guard)
            nl = self.neighbours.nl
            sigma = self.rho[:nc] / self.rho0 - 1.0 - sv.target
            self.df_stats["guards"] += 1
            sv.begin(self.x, self.n_steps + 1, self.t + dt)
        op = sv.operator(nl, 0.5 * dt * dt, 0.0, eps=0.0, ju=(self.v, self._jv))
        self._lps_build(nl, op)
        self._rows_solved(op, sv._counts)
        if self.n_steps % self.power_every == 0:
            self.df_stats["lambda_max"] = self.lambda_max(op)
        if self.terms.stress is not None:
            # the artificial stress's pressure in RATES: that of the last step's whole multiplier
            self.p[:nc] = self.p_of_lam(self.lam[:nc], slice(0, nc))
        # the warm starts: half of each solve's last multipliers (lam holds lam_v + lam_d of the last step)
        lam_d = self.lam[:nc]
        lam_d -= self.lam_div
        lam_d *= self.warm
        self.lam_div *= self.warm
        # 2. DIVERGENCE: A lam_v = (dt/2) J v^n; v' = v^n - dt M^-1 J^T lam_v, J v' = (2/dt) (its last residual)
        self._b[:] = 0.5 * dt * self._jv
        k_v, e_v = self.jacobi(op, self.lam_div, 2.0, self.div_tol_factor * prm.df_tol, self.min_div_sweeps)
        self.kick(dt, op, self.lam_div)
        np.copyto(self._v0, self.v)
        np.copyto(self._rv, self._r)
        # 3. RATES: f' = f(r^n, v') of the non-pressure terms, the body force at t^n
        ramp_body(s, self.terms.body, self.t)
        self.rates(self.f)
        # 4. free velocity v* = v' + dt f'
        self.v[:nf] += dt * self.f
        # 5. DENSITY: A lam_d = s / q; symplectic s = sigma + dt J v*, q = 2; trapezoidal s = sigma + (dt/2) J (v' + v*),
        #    q = 1; v^{n+1} = v* - dt M^-1 J^T lam_d
        trapezoidal = self.trapezoidal
        j_pairs(nc, nf, op.gptr, op.gidx, op.gvec, self.m, self.v, self._jv)
        if trapezoidal:
            self._b[:] = sigma + 0.5 * dt * self._jv + self._rv
            q = 1.0
        else:
            self._b[:] = 0.5 * (sigma + dt * self._jv)
            q = 2.0
        k_d, e_d = self.jacobi(op, lam_d, q, prm.df_tol, self.min_dens_sweeps)
        self.kick(dt, op, lam_d)
        lam_d += self.lam_div                       # lam = lam_v + lam_d: the step's whole constraint impulse / dt
        # 6. positions: symplectic r^{n+1} = r^n + dt v^{n+1}; trapezoidal r^n + (dt/2) (v' + v^{n+1})
        if trapezoidal:
            advance(nf, 0.5 * dt, self.x, self._v0, self.kind, b.lo, b.length, b.periodic)
            advance(nf, 0.5 * dt, self.x, self.v, self.kind, b.lo, b.length, b.periodic)
        else:
            advance(nf, dt, self.x, self.v, self.kind, b.lo, b.length, b.periodic)
        # 6b. the bodies at t^{n+1}, optional particle shifting on r^{n+1}, the clock (Constrained.end_step)
        self.end_step(dt)
        err = self.check()
        self._record(dt, k_v, k_d, e_v, e_d, t0)
        return err

    # ------------------------------------------------------------------ pieces
    def _rows_solved(self, op, counts):
        """1/D on the rows the solves take (0 on the rows left out: fewer pairs than min_neighbours, or D = 0), the
        multipliers' lower bounds (the solver's with a free surface: 0, or -inf on rows by place inside; else -inf)."""
        d = op.diag
        keep = d > 0.0
        keep[:self.nf] &= counts[:self.nf] >= self.min_neighbours     # the rule is the fluid's
        if self.nc > self.nf:
            # wall rows: left out where their diagonal is below wall_d_min of the fluid rows' median (a wall row at the
            # edge of the fluid, a few pairs deep: its Jacobi step omega r / D would be set by those few pairs)
            keep[self.nf:] &= d[self.nf:] >= self.wall_d_min * float(np.median(d[:self.nf]))
        self._inv_d[:] = 0.0
        np.divide(1.0, d, out=self._inv_d, where=keep)
        self._lo[:] = self.solver.lo if self.unilateral else -np.inf
        self.df_stats["left_out"] = max(self.df_stats["left_out"], int(self.nc - np.count_nonzero(keep)))

    def jacobi(self, op, x, q, tol, k_min):
        """Relaxed Jacobi sweeps on A x = self._b in place from x (``omega``; x >= the bounds ``_lo``) until the
        mean error of the predicted constraint q (b - A x) is <= tol after at least ``k_min`` sweeps, or
        ``max_sweeps``; returns (sweeps, final mean error)."""
        a = (op.n_rows, op.n_moving, op.gptr, op.gidx, op.gvec, self.m, op.coef, op.project)
        if op.project:
            self._b -= self._b.mean()
        x[self._inv_d == 0.0] = 0.0
        np.maximum(x, self._lo, out=x)
        _residual(*a, self._b, x, self._tmp, self._ax, self._r)
        self._residual_lps(x)
        k = 0
        err = _mean_error(self._r, q, self._inv_d, self._lo)
        while (k < k_min or err > tol) and k < self.max_sweeps:
            _sweep(x, self._r, self._inv_d, self._lo, self.relaxation())
            _residual(*a, self._b, x, self._tmp, self._ax, self._r)
            self._residual_lps(x)
            err = _mean_error(self._r, q, self._inv_d, self._lo)
            k += 1
        if err > tol:
            self.df_stats["unconverged"] += 1
        return k, err

    def kick(self, dt, op, lam):
        """v -= dt M^-1 J^T lam on the fluid rows: each solve's (2/dt) sum_j Omega_ij lam_j."""
        minv_jt_pairs(self.nf, self.nc, op.gptr, op.gidx, op.gvec, self.m, lam, self._tmp)
        self.v[:self.nf] -= dt * self._tmp

    def _lps_build(self, nl, op):
        """With ``lps_c_factor``: S at these lists (consph.sph.mls's fit as a matrix), W = D / mean(D) and E's diagonal
        added to op.diag; else nothing."""
        self._lps = None
        if self.lps_c_factor is None:
            return
        s, nc = self.scene, self.nc
        x, im = nl.geometry()
        s_self, s_vals = np.zeros(nc), np.zeros(nl.indices.shape[0])
        _mls_weights(nc, s.kernel.tag, s.h, nl.offsets, nl.indices, x, im, s_self, s_vals)
        d = op.diag.copy()
        wgt = d / max(float(d[d > 0.0].mean()), 1e-300)
        eps = 1.0 / (float(self.m[:nc].mean()) * (self.lps_c_factor * s.u_ref) ** 2)
        _lps_diag(nc, nl.offsets, nl.indices, s_self, s_vals, wgt, eps, op.diag)
        self._lps = (nl.offsets, nl.indices, s_self, s_vals, wgt, eps)

    def _residual_lps(self, x):
        """self._r -= E x (and self._ax += E x) with the LPS compliance, if built."""
        if self._lps is not None:
            e = self._e
            e[:] = 0.0
            _lps_apply(self.nc, *self._lps, x, self._y, e)
            self._ax += e
            self._r -= e

    def relaxation(self):
        """The sweeps' relaxation: omega, or less where the last lambda_max(D^-1 A) estimate asks (stable_margin)."""
        lm = self.df_stats["lambda_max"]
        return min(self.omega, self.stable_margin / lm) if lm > 0.0 else self.omega

    def lambda_max(self, op, iters=30):
        """lambda_max(D^-1 A) (A + E with the LPS compliance) on the rows solved, by power iteration from a fixed start (Jacobi with omega is stable
        on a mode mu only while omega mu <= 2)."""
        rng = np.random.default_rng(0)
        y = rng.standard_normal(self.nc) * (self._inv_d > 0.0)
        lam = 0.0
        for _ in range(iters):
            n = float(np.linalg.norm(y))
            if n == 0.0:
                return 0.0
            y /= n
            _residual(op.n_rows, op.n_moving, op.gptr, op.gidx, op.gvec, self.m, op.coef, op.project,
                      np.zeros(self.nc), y, self._tmp, self._ax, self._r)
            self._residual_lps(y)                  # the operator the sweeps use: A + E with the LPS compliance
            z = self._ax * self._inv_d
            lam = float(y @ z)
            y = z
        return lam

    def _record(self, dt, k_v, k_d, e_v, e_d, t0):
        """The step's record (steps.csv) and the run's sweep totals; the compression is the step check's."""
        st = self.df_stats
        smean, smax = self.last_compression
        st["div_sweeps"] += k_v
        st["dens_sweeps"] += k_d
        st["div_max"] = max(st["div_max"], k_v)
        st["dens_max"] = max(st["dens_max"], k_d)
        el = jitclock.now() - t0
        st["solve_s"] = st.get("solve_s", 0.0) + el          # (absent from checkpoints written before session 22)
        self.solver.last = dict(step=self.n_steps, t=self.t, dt=dt, div_sweeps=k_v, dens_sweeps=k_d, div_error=e_v,
                                dens_error=e_d, sigma_mean=smean, compression_max=smax, solve_s=el)

    def summary(self):
        """The run's compression (Constrained.compression); sweeps per step of each solve, lambda_max(D^-1 A)."""
        st, n, comp = self.df_stats, max(self.n_steps, 1), self.compression()
        return {"compression": comp, "compression_bound": self.compression_bound(), "constraint_solver": dict(
                           div_sweeps_per_step=st["div_sweeps"] / n, dens_sweeps_per_step=st["dens_sweeps"] / n,
                           div_sweeps_max=st["div_max"], dens_sweeps_max=st["dens_max"],
                           unconverged_solves=st["unconverged"], mean_compression=comp["mean"],
                           max_compression=comp["max"], lambda_max_DinvA=st["lambda_max"],
                           relaxation=self.relaxation(), guards=st["guards"],
                           min_neighbours=self.min_neighbours, rows_left_out_max=st["left_out"],
                           solve_s=st.get("solve_s", 0.0))}


class DFTrapezoidal(DF):
    """The ``df_trapezoidal`` formulation: ``df`` with the trapezoidal position update (module docstring, 5-6)."""

    trapezoidal = True


class DFLPS(DF):
    """The ``df_lps`` formulation: ``df`` with the local projection stabilisation's compliance on both solves,
    A + E, E = eps (I - S)^T W (I - S) (Becker & Braack 2001; Dohrmann & Bochev 2004): S the linear-MLS reproduction
    of lam over the constraint rows (consph.sph.mls's fit as a matrix), W = D / mean(D), eps = 1 / (m c_eq^2) with
    c_eq = 10 u_ref (spook's compliance).  E leaves a linear lam untouched (hydrostatics) and makes the particle-scale
    part of lam compliant: the near-null band of A that the sweeps otherwise fill (docs/decisions.md, 'df
    formulation')."""

    lps_c_factor = 10.0
