"""Constrained (Lagrange-multiplier) incompressible SPH on the seed's predictor-corrector.

The density constraints sigma_j = rho_j / rho0 - 1 = 0 of every fluid particle
(Ellero, Serrano & Espanol 2007, Eq. 20; see :mod:`consph.schemes.constrained.constraints`) are
enforced by multipliers lam_j whose force on particle i is
-(1/m_i) sum_j lam_j grad_i sigma_j (Ellero et al. 2007, Eq. 21; Bodin, Lacoursiere
& Servin 2012, Sec. 3).  One step:

1. predictor   r^{n+1} = r^n + dt v^n + dt^2/2 f^n,  v^{n+1/2} = v^n + dt f^n
2. RATES       f^{n+1/2} = f(r^{n+1}, v^{n+1/2}; lam^n)   (constraint force with lam^n)
3. corrector   v^{n+1} = v^{n+1/2} + dt/2 (f^{n+1/2} - f^n)
3b. SHIFT      optional (scene declares Shifting): r^{n+1} -= D grad C, v^{n+1} += dr . grad v
               (Lind et al. 2012, consph.sph.shifting), before the projections, so that the
               position projection ends with max |sigma| <= tol and the velocity projection
               with J v = 0 on the shifted particles (tests/test_shifting.py)
4. SOLVE       (a) positions: r' = r^{n+1} + sum_j Omega_ij dlam_j,
                   Omega_ij = -(dt^2 / (2 m_i)) grad_i sigma_j, until max |sigma(r')| <= tol;
               (b) velocities (velocity = "rattle", default): v'' = v' + (2/dt) sum_j Omega_ij dmu_j
                   = v' - dt M^-1 J^T dmu with J v'' = 0, lam^{n+1} = lam^n + dmu;
               (velocity = "seed": v' = v^{n+1} + (2/dt) sum_j Omega_ij dlam_j, lam += dlam).

**lam is a total carried by f; the solves find increments.**  f^n, and hence the
predictor and RATES, already carry the constraint force of lam^n, so a still column
in equilibrium has sigma = 0 after the predictor and J v = 0 after the corrector:
both increments vanish and its pressure is not applied twice.  After (b) f^n is
updated to carry lam^{n+1}.

The projections (a) and (b), their measured design choices, the free surface and the
periodic mean mode are documented in :mod:`consph.schemes.constrained.solver`.

Pressure.  Comparing the constraint force -(lam_a m_b / m_a + lam_b)/rho0 grad_a W_ab
(consph.sph.pairs.constraint_force) with the SPH pressure force
-m_b (p_a / rho_a^2 + p_b / rho_b^2) grad_a W_ab at rho = rho0 gives
p_j = lam_j rho0 / m_j (Pa); wall pressures are the wall multipliers with a free
surface, else extrapolated from the fluid (Adami, Hu & Adams 2012, Eq. 27).  In fully
periodic scenes lam (so p) is defined up to a constant (its mean is projected out).

References
----------
- Ellero, M., Serrano, M. & Espanol, P. (2007), Incompressible smoothed particle
  hydrodynamics, J. Comput. Phys. 226, 1731-1752.
- Bodin, K., Lacoursiere, C. & Servin, M. (2012), Constraint fluids, IEEE TVCG 18(3), 516-526.
- Andersen, H.C. (1983), Rattle: a "velocity" version of the Shake algorithm for
  molecular dynamics calculations, J. Comput. Phys. 52, 24-34.
- Adami, S., Hu, X.Y. & Adams, N.A. (2012), J. Comput. Phys. 231, 7057-7075.
- Lind, S.J., Xu, R., Stansby, P.K. & Rogers, B.D. (2012), J. Comput. Phys. 231, 1499-1523.
- Monaghan, J.J. (1992), Smoothed particle hydrodynamics, Annu. Rev. Astron. Astrophys. 30,
  543-574 (the artificial viscosity, applied where the scene declares it).
"""
import os
from dataclasses import dataclass

import numpy as np

from consph.schemes import timestep
from consph.sph.boundaries import extrapolate_walls
from consph.schemes.constrained.constraints import density, reference_density
from consph.schemes.diagnostics import check_state
from consph.errors import ParameterError, check_range
from consph.schemes.integrate import correct, max_norm, predict
from consph.sph.neighbours import VerletList
from consph.schemes.constrained.precond import AMGCache
from consph.schemes.constrained.solver import Projections
from consph.schemes.constrained.solvers import power_start
from consph.sph.rates import declared_terms, ramp_body, fluid_rates, viscous_eigenvalue
from consph.sph.scene import ArtificialViscosity, DensityDiffusion, FreeSurface, Shifting, Walls
from consph.sph.shifting import shift

VELOCITY_MODES = ("rattle", "seed")
QP_SOLVERS = ("auto", "osqp", "mprgp")
PRECONDITIONERS = ("auto", "jacobi", "schwarz", "amg")


@dataclass(frozen=True)
class ConstrainedParams:
    """Scheme parameters.

    cfl : flow Courant number in (0, 1]          dt : forced time step (s) or None (adaptive)
    tol : max |sigma| after the solve, [1e-12, 0.1]; default 1e-3, from the speed-against-error study
        (validation/README.md, session 5; one thread, tol 1e-4 / 1e-3 / 1e-2): the dam-break front
        (N = 40, 80) 7.5 / 6.3 / 7.5 % and 9.6 / 8.8 / 8.2 % against Koshizuka & Oka, within its
        run-to-run spread; the impact (N = 40) peak P 1.52 / 1.26 / 5.98, RMS 0.288 / 0.287 / 0.308;
        the hydrostatic tank filtered RMS 0.78 / 0.58 / 5.98 %, E_kin / E_pot 4.7e-7 / 9.6e-7 / 8.6e-5;
        the perturbed tank E_kin / E_pot 6.7e-7 / 1.3e-6 / 1.9e-5; the solve 2.1 - 2.7 times cheaper at
        1e-3 than at 1e-4 (products per step: dam break N = 80 255 -> 125, hydrostatic 47 -> 15).
        1e-2 spoils the still tanks and the impact.  Taylor-Green sets its own (consph.cases.taylorgreen)
    max_iter : Gauss-Newton iteration limit, 1 .. 1000
    cg_max_iter : inner CG / MPRGP iteration limit, 1 .. 10^6
    rho_err_bound : stop when max |rho/rho0 - 1| exceeds it
    skin : Verlet skin as a fraction of the kernel support, >= 0
    velocity : "rattle" (projection, default) or "seed" (the seed's (2/dt) Omega lam kick only)
    unilateral : None (auto: True iff the scene has FreeSurface), True (only with FreeSurface) or
        False (only without)
    qp_solver : "auto", "osqp" or "mprgp" (unilateral solves)
    warm_start : warm-start the first CG solve of a step from the previous step's increment
    compliance : relative regularisation eps / mean(diag A) of the velocity solve, on the total
        multiplier (see the module docstring), [0, 0.1]; default 1e-6 (= consph.schemes.constrained.solvers.EPS_REL)
    proximal : relative proximal regularisation eps_p / mean(diag A) of the velocity solve's
        increment, (A + eps_p I) dmu = rhs, [0, 0.1]; default 3e-4 (see consph.schemes.constrained.solver: the
        proximal point method across steps; it leaves the near-null modes of J^T where lam^n had
        them instead of chasing them).  1e-3 is faster on still water (the hydrostatic tank 41
        products per step against 47) but leaves the perturbed tank 10 times more kinetic energy
    precond : the equality solves' preconditioner: "auto" (default: Jacobi, and the additive
        Schwarz preconditioner of consph.schemes.constrained.schwarz from a solve's SCHWARZ_AFTER-th iteration on),
        "schwarz", "jacobi" or "amg" (smoothed aggregation on the explicit A, optional extra
        ``amg``; consph.schemes.constrained.precond: measured not to pay, kept for the comparison).  Unilateral
        solves use Jacobi-scaled MPRGP with every choice but "amg"
    av_speed : the speed c (m/s) of Monaghan's artificial viscosity where the scene declares
        ArtificialViscosity(alpha); None: 10 u_ref.  The scheme has no sound speed: with
        c = c0_factor u_ref (make_constrained) it carries the same numerical viscosity
        nu = alpha c h / (2 (d + 2)) as WCSPH (Monaghan 1992, Eq. 4.2, set equal to the
        2 (d + 2) laminar form of consph.sph.pairs.laminar_viscosity at rho_a = rho_b)
    surface_deficit : None (default): with a free surface every row is unilateral.  A number in
        (0, 1]: a fluid row is unilateral only where sigma < -surface_deficit (a kernel deficit,
        the surface) and an equality inside the fluid; wall rows stay unilateral.  Measured with
        0.02 on the dam break (N = 40): the bottom layer breaks up after T ~ 2.3 and pressure
        spikes grow (99th percentile 30 kPa against 4 kPa), so it is not the default.
    """
    cfl: float = 0.25
    dt: float | None = None
    tol: float = 1e-3
    max_iter: int = 20
    cg_max_iter: int = 5000
    rho_err_bound: float = 0.1
    skin: float = 0.3
    velocity: str = "rattle"
    unilateral: bool | None = None
    qp_solver: str = "auto"
    warm_start: bool = True
    surface_deficit: float | None = None
    compliance: float = 1e-6
    proximal: float = 3e-4
    precond: str = "auto"
    av_speed: float | None = None

    def __post_init__(self):
        check_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        if self.dt is not None:
            check_range("dt", self.dt, 0.0, lo_open=True)
        check_range("tol", self.tol, 1e-12, 0.1)
        for name, hi in (("max_iter", 1000), ("cg_max_iter", 10 ** 6)):
            val = getattr(self, name)
            check_range(name, val, 1, hi)
            if int(val) != val:
                raise ParameterError(name, val, "an integer")
        check_range("rho_err_bound", self.rho_err_bound, 0.0, 1.0, lo_open=True)
        check_range("skin", self.skin, 0.0, 1.0)
        if self.surface_deficit is not None:
            check_range("surface_deficit", self.surface_deficit, 0.0, 1.0, lo_open=True)
        if self.velocity not in VELOCITY_MODES:
            raise ParameterError("velocity", self.velocity, "one of " + ", ".join(VELOCITY_MODES))
        if self.unilateral not in (None, True, False):
            raise ParameterError("unilateral", self.unilateral, "None, True or False")
        check_range("compliance", self.compliance, 0.0, 0.1)
        check_range("proximal", self.proximal, 0.0, 0.1)
        if self.compliance == 0.0 and self.proximal == 0.0:
            # wall rows whose kernels reach no fluid have a zero diagonal: the velocity solve needs one of the two
            raise ParameterError("compliance", self.compliance, "> 0 when proximal = 0 (the velocity solve needs a "
                                 "regularisation: constraint rows without moving neighbours have a zero diagonal)")
        if self.av_speed is not None:
            check_range("av_speed", self.av_speed, 0.0, lo_open=True)
        if self.precond not in PRECONDITIONERS:
            raise ParameterError("precond", self.precond, "one of " + ", ".join(PRECONDITIONERS))
        if self.precond == "amg":
            from consph.schemes.constrained.precond import require_pyamg
            require_pyamg()
        if self.qp_solver not in QP_SOLVERS:
            raise ParameterError("qp_solver", self.qp_solver, "one of " + ", ".join(QP_SOLVERS))


class Constrained(Projections):
    """The constrained integrator; owns the state (``x, v, rho, p``) of a Scene.

    Same interface as :class:`consph.schemes.wcsph.WCSPH`.  ``lam`` (N + 1,) holds the
    multipliers (J, per metre of depth in 2D; 0 for wall rows) and, last, the
    constraint rest density rho0 (kg/m^3), the layout fluid_rates expects.
    """

    name = "constrained"

    def __init__(self, scene, params):
        self.scene, self.params = scene, params
        pa = scene.particles
        self.x = scene.wrapped(pa.x)
        self.v, self.p, self.m, self.kind = pa.v.copy(), pa.p.copy(), pa.m.copy(), pa.kind
        self.nf = nf = pa.n_fluid
        self.t, self.n_steps = 0.0, 0
        self.neighbours = VerletList(scene.box, scene.support, params.skin * scene.support)
        nl = self.neighbours.update(self.x)
        self.rho0 = reference_density(scene, nl, self.m)
        has_fs = scene.has(FreeSurface)
        if params.unilateral and not has_fs:
            raise ParameterError("unilateral", True, "only for scenes that declare FreeSurface()")
        if params.unilateral is False and has_fs:
            # equality rows at a free surface pull every surface particle in until its kernel is full
            raise ParameterError("unilateral", False, "True or None (auto) for a scene that declares FreeSurface()")
        self.unilateral = has_fs if params.unilateral is None else bool(params.unilateral)
        # constraint rows: the fluid, and with unilateral constraints the walls too (see module docstring)
        self.nc = nc = pa.n if self.unilateral else nf
        self.rho = np.full(pa.n, self.rho0)
        density(nc, scene.kernel, scene.h, nl, self.m, scene.dim, self.rho[:nc])
        self.lam = np.zeros(pa.n + 1)
        self.lam[-1] = self.rho0
        self.lam[:nf] = pa.p[:nf] * self.m[:nf] / self.rho0    # an initial pressure field: lam = p V0
        self.project = bool(np.all(scene.box.periodic)) and pa.n == nf
        self._terms(scene)
        self.vg = self.v.copy()
        if nc > nf:
            self._initial_wall_multipliers(nl)
        self.f = np.zeros((nf, scene.dim))
        self._f_new = np.zeros_like(self.f)
        self._drho = np.zeros(nf)
        self._dr = np.zeros((nf, scene.dim))
        self._dlam = np.zeros(nc)
        self._tmp = np.zeros((nf, scene.dim))
        self._dlam_prev = np.zeros(nc)
        self._mprgp_cache = {}
        self._power = power_start(nc)           # MPRGP's power-iteration vector, continued across solves
        self._lo = np.zeros(nc)                 # lower bounds of the multipliers (unilateral: 0 or -inf)
        self._amg = AMGCache() if params.precond == "amg" else None
        self._sw = None
        self.rates(self.f)
        self.visc_eig = viscous_eigenvalue(self, self._av)
        timestep.check_forced(self.params.dt, self.dt_limits())
        self.last = {}
        self.stats = dict(gn_iters=0, cg_iters=0, vel_iters=0, solve_s=0.0, max_residual=0.0, qp_solver=None)
        self._log = None

    # ------------------------------------------------------------------ setup
    def _terms(self, scene):
        """Parameter arrays of the declared terms; None for the others (pruned by numba)."""
        self._visc, self._morris, self._body = declared_terms(scene, self.rho0)
        # Monaghan (1992) artificial viscosity with the speed av_speed (no sound speed here);
        # DensityDiffusion is not applied: the constrained density is a summation, not evolved
        av = scene.term(ArtificialViscosity)
        c = self.params.av_speed if self.params.av_speed is not None else 10.0 * scene.u_ref
        self._av = np.array([av.alpha, c]) if av and av.alpha > 0 else None
        self._walls = scene.has(Walls)
        self._shifting = scene.term(Shifting)

    def _initial_wall_multipliers(self, nl):
        """Wall rows start from the wall pressure of the initial fluid pressure field (Adami et
        al. 2012, Eq. 27, with the body force), lam_w = p_w m_w / rho0, where their density
        constraint is active (sigma_w >= 0); else 0."""
        s, nf = self.scene, self.nf
        p = self.p.copy()
        eos = np.array([self.rho0, 1.0, 7.0])     # only to satisfy the signature: rho is a scratch copy
        extrapolate_walls(nf, s.kernel.kid, s.h, s.kernel.support, nl.offsets, nl.indices, self.x, s.box.length,
                          s.box.periodic, self.v, self.rho.copy(), p, self._body, eos, self.vg.copy())
        sig = self.rho[nf:self.nc] / self.rho0 - 1.0
        self.lam[nf:self.nc] = np.where(sig >= -1e-12, np.maximum(p[nf:], 0.0) * self.m[nf:self.nc] / self.rho0, 0.0)

    def rates(self, f):
        """RATES at the current state with the constraint force of the current lam, into f."""
        s = self.scene
        b = s.box
        nl = self.neighbours.update(self.x)
        if self._walls:
            extrapolate_walls(self.nf, s.kernel.kid, s.h, s.kernel.support, nl.offsets, nl.indices, self.x,
                              b.length, b.periodic, self.v, self.rho, self.p, None, None, self.vg)
        fluid_rates(self.nf, s.kernel.kid, s.h, s.kernel.support, nl.offsets, nl.indices, self.x, b.length,
                    b.periodic, self.v, self.vg, self.rho, self.p, self.m, None, self._visc, self._morris, self._av,
                    self._body, None, self.lam, f, self._drho)

    # ------------------------------------------------------------------ time step
    def dt_limits(self):
        """Flow CFL on max(|v|max, u_ref), viscous and force limits (s); no sound speed."""
        vmax = max_norm(self.v, self.nf)
        fmax = max_norm(self.f, self.nf)
        return timestep.limits(h=self.scene.h, cfl=self.params.cfl, visc_eig=self.visc_eig, fmax=fmax,
                               c0=None, vmax=vmax, u_ref=self.scene.u_ref)

    def stable_dt(self):
        """Forced dt if given, else the smallest limit."""
        return timestep.forced_or_stable(self.params.dt, self.dt_limits())

    # ------------------------------------------------------------------ the step
    def step(self, dt):
        """Advance by ``dt`` (s); returns max |rho/rho0 - 1| over fluid."""
        b = self.scene.box
        # 1. predictor: r^{n+1} = r^n + dt v^n + dt^2/2 f^n, v^{n+1/2} = v^n + dt f^n (f^n carries lam^n)
        predict(self.nf, dt, self.x, self.v, self.f, self.rho, None, self.kind, b.lo, b.length, b.periodic)
        # (gravity ramp: the body force of RATES at t^{n+1}, Gravity.factor)
        ramp_body(self.scene, self._body, self.t + dt)
        # 2. RATES: f^{n+1/2} = f(r^{n+1}, v^{n+1/2}; lam^n), constraint force -(1/m_i) sum_j lam_j grad_i sigma_j
        self.rates(self._f_new)
        # 3. corrector: v^{n+1} = v^{n+1/2} + dt/2 (f^{n+1/2} - f^n); f^n <- f^{n+1/2}
        correct(self.nf, dt, self.v, self.f, self._f_new, self.rho, None, None)
        # 3b. optional particle shifting on r^{n+1}, delta r = -D grad C (Lind et al. 2012, ISPH), before
        #     the projections, so that sigma(r') = 0 and J v'' = 0 hold at the end of the step
        if self._shifting is not None:
            s, nl = self.scene, self.neighbours.nl
            # scratch: _tmp (dr), _f_new (dv; copied into f by the corrector), _drho (drho; unused here)
            shift(self.nf, s.kernel.kid, s.h, s.kernel.support, nl.offsets, nl.indices, nl.rij, nl.dist, self.x,
                  self.v, self.rho, self.m, self._shifting.A, dt, self._tmp, self._f_new, self._drho, b.lo,
                  b.length, b.periodic, self._shifting.speed(s.u_ref))
        # 4. SOLVE: A dlam = sigma, A = (dt^2/2) J M^-1 J^T; r' = r + Omega dlam, v' = v + (2/dt) Omega dlam,
        #    lam^{n+1} = lam^n + dlam, f^n += -(1/m) J^T dlam; RATTLE: A mu = (dt/2) J v', v'' = v' - dt M^-1 J^T mu
        self.solve(dt)
        self.t += dt
        self.n_steps += 1
        return check_state(self.x, self.v, self.rho, self.nf, b, self.rho0,
                           self.params.rho_err_bound, self.n_steps, self.t, one_sided=self.unilateral)

    # ------------------------------------------------------------------ outputs
    def pressure(self):
        """Pressure (Pa): p_j = lam_j rho0 / m_j on constraint rows; other walls extrapolated (Adami et al. 2012, Eq. 27)."""
        nf, s = self.nf, self.scene
        self.p[:self.nc] = self.lam[:self.nc] * self.rho0 / self.m[:self.nc]
        if self._walls and self.nc == nf:
            nl = self.neighbours.update(self.x)
            eos = np.array([self.rho0, 1.0, 7.0])     # only to satisfy the signature: rho is a scratch copy
            extrapolate_walls(nf, s.kernel.kid, s.h, s.kernel.support, nl.offsets, nl.indices, self.x,
                              s.box.length, s.box.periodic, self.v, self.rho.copy(), self.p, self._body, eos,
                              self.vg.copy())
        return self.p

    def resolved(self):
        """Scheme parameters resolved for this scene, for metrics.json."""
        prm = self.params
        return {"h": self.scene.h, "dx": self.scene.dx, "rho0": self.scene.rho0, "rho0_constraint": self.rho0,
                "kernel": self.scene.kernel.name, "skin": prm.skin, "tol": prm.tol, "max_iter": prm.max_iter,
                "velocity": prm.velocity, "compliance": prm.compliance, "proximal": prm.proximal, "precond": prm.precond, "unilateral": self.unilateral, "periodic_projection": self.project,
                "terms": [type(t).__name__ for t in self.scene.terms],
                "av_speed": None if self._av is None else float(self._av[1]),
                "terms_not_applied": ["DensityDiffusion"] if self.scene.has(DensityDiffusion) else []}

    def log_step(self, out_dir):
        """Append the last step's solver record to out_dir/steps.csv."""
        if not self.last:
            return
        cols = ("step", "t", "dt", "residual_before", "residual_after", "gn_iters", "cg_iters", "vel_iters",
                "active", "solve_s")
        if self._log is None:
            self._log = open(os.path.join(out_dir, "steps.csv"), "w", buffering=1)   # line-buffered: a killed run keeps its rows
            self._log.write(",".join(cols) + "\n")
        self._log.write(",".join(repr(self.last[c]) for c in cols) + "\n")

    def close_log(self):
        if self._log is not None:
            self._log.close()
            self._log = None

    def summary(self):
        """Solver statistics merged into metrics.json."""
        n = max(self.n_steps, 1)
        st = self.stats
        return {"constraint_solver": dict(st, gn_iters_per_step=st["gn_iters"] / n, cg_iters_per_step=st["cg_iters"] / n,
                                          vel_iters_per_step=st["vel_iters"] / n,
                                          mprgp_expansions_undone=self._mprgp_cache.get("undone", 0))}


def make_constrained(scene, p):
    """The constrained scheme from case parameters ``p`` (consph.cases.base.CaseParams)."""
    kw = dict(cfl=p.cfl, dt=p.dt, tol=p.tol, rho_err_bound=p.rho_err_bound, av_speed=p.c0_factor * scene.u_ref)
    for name in ("max_iter", "velocity", "qp_solver", "precond", "compliance", "proximal"):
        if hasattr(p, name):
            kw[name] = getattr(p, name)
    return Constrained(scene, ConstrainedParams(**kw))
