"""Parameters of the constrained scheme: the integrator's (:class:`ConstrainedParams`) and its
constraint solver's tuning (:class:`SolverParams`), frozen and validated at construction.

Every field is a ``--set`` name (docs/conventions.md); the resolved values go into
metrics.json.  The figures behind each default are in docs/decisions.md.
"""
import dataclasses
from dataclasses import dataclass, field

from consph.schemes.base import ORDERINGS
from consph.errors import ParameterError, check_integer, check_range
from consph.registry import Registry

VELOCITY_MODES = Registry("velocity", {
    "rattle": "the velocity projection J v'' = 0 (default)",
    "seed": "the seed notes' kick v' = v + (2/dt) Omega lam only",
})
# the implementations register themselves in consph.schemes.constrained.solver (lazy: importing the
# parameters does not import the jitted solvers)
QP_SOLVERS = Registry("qp_solver", {
    "auto": "consph.schemes.constrained.solver:AutoQP",
    "osqp": "consph.schemes.constrained.solver:OSQPQP",
    "mprgp": "consph.schemes.constrained.solver:MPRGPQP",
})
# how the multipliers are found (issue 15): descriptions; consph.schemes.constrained.solver reads the name
FORMULATIONS = Registry("formulation", {
    "projection": "position projection, then the velocity projection with A = (dt^2/2) J M^-1 J^T",
    "stabilised": "the velocity projection with A + stab_eps (c L - A), L the compact Laplacian (Rhie-Chow idea)",
    "spook": "one regularised, stabilised velocity-level solve per step (SPOOK, Bodin et al. 2012), symplectic Euler",
})

# the SPOOK formulation's constraint target on fluid rows (consph.schemes.constrained.spook)
SPOOK_TARGETS = Registry("spook_sigma", {
    "mls": "the linear-MLS fit of sigma (consph.sph.mls): no particle-scale content",
    "raw": "the summation density's sigma",
})

# the SPOOK formulation's wall rows (consph.schemes.constrained.spook)
SPOOK_WALLS = Registry("spook_walls", {
    "constraints": "with a free surface the wall rows carry unilateral constraints of their own (as projection)",
    "extrapolated": "the wall multipliers from the fluid's pressure (Adami et al. 2012, Eq. 27), the fluid rows alone solved",
})

PRECONDITIONERS = Registry("precond", {
    "auto": "consph.schemes.constrained.solver:AutoPrecond",
    "jacobi": "consph.schemes.constrained.solver:JacobiPrecond",
    "schwarz": "consph.schemes.constrained.solver:SchwarzPrecond",
    "amg": "consph.schemes.constrained.solver:AMGPrecond",
})


@dataclass(frozen=True)
class SolverParams:
    """Tuning of the constraint solver (consph.schemes.constrained.solver); dimensionless unless stated.

    cg_fraction : (0, 1], the inner position solves stop at max |linear residual| <= cg_fraction tol
    vel_fraction : (0, 1], the velocity solve's tolerance on (dt/2) |J v''| is vel_fraction tol
    active_rel : [0, 1), a unilateral multiplier counts as active above active_rel x the largest
    drift_gain : [0, 2], the fraction of a compression beyond drift_band tol that the unilateral velocity
        solve removes in one step (a deadband Baumgarte / SPOOK drift term; 0: J v'' <= 0 there)
    drift_band : [0, 1], the deadband of the drift term, in units of tol
    proportion_max : >= 0, MPRGP also proportions when the rows at their bound hold the max-norm
        criterion by this factor over the free rows (0: Dostal's 2-norm test alone)
    position_compliance : [0, 0.1], eps / mean(diag A) of the position solves
    abar : (0, 2), MPRGP's expansion step x 1 / ||A~|| (the theory allows up to 2)
    npow_warm, npow_cold : 1 .. 100, power steps of an MPRGP solve that continues the previous solve's
        vector / that starts a fresh vector with the previous norm estimate
    osqp_max_n : 0 .. 10^6, qp_solver "auto" takes OSQP (explicit A) up to this many constraint rows
    schwarz_after : 0 .. 10^6, precond "auto": Jacobi-PCG iterations of a solve before the step's
        additive Schwarz preconditioner is built
    schwarz_block : [1, 50], the Schwarz blocks' edge in particle spacings
    schwarz_grids : 1 or 2, block grids (the second shifted by half a block)
    amg_rebuild_iters : 1 .. 10^6, precond "amg": a solve needing more CG iterations rebuilds the hierarchy
    spook_c_factor : [1, 10^4], formulation "spook": the equivalent sound speed c_eq = spook_c_factor u_ref
        of the compliance eps = 1 / (m c_eq^2) (J^-1): the multipliers' stiffness is a Tait EOS's at c_eq
    spook_tau : [0, 100], formulation "spook": the relaxation time of a constraint violation, in steps (d = tau / dt)
    spook_sigma : formulation "spook": the constraint target, "mls" (the fluid rows' sigma by its linear-MLS
        fit, default) or "raw" (the summation density's sigma)
    spook_walls : formulation "spook": a name of SPOOK_WALLS, how the walls carry pressure ("constraints":
        wall rows are constraint rows with a free surface, as in projection; "extrapolated": lam_w = p_w m_w / rho0
        with p_w the Adami et al. 2012 extrapolation of the fluid pressure, updated before RATES)
    spook_p_tol : (0, 1], formulation "spook": the solve stops where its max residual, as a pressure error
        rho0 c_eq^2 |r| / (2 Y), is below spook_p_tol rho0 u_ref^2
    spook_guard : (0, 1], formulation "spook": a step that starts with max sigma above it (the summation density's)
        first projects the positions to max sigma <= spook_guard / 2 (a guard, not a stage)
    """
    cg_fraction: float = 0.25
    vel_fraction: float = 0.1
    active_rel: float = 1e-8
    drift_gain: float = 1.0
    drift_band: float = 0.5
    proportion_max: float = 1.0
    position_compliance: float = 1e-6
    abar: float = 1.9
    npow_warm: int = 1
    npow_cold: int = 5
    osqp_max_n: int = 100
    schwarz_after: int = 20
    schwarz_block: float = 6.0
    schwarz_grids: int = 2
    amg_rebuild_iters: int = 40
    spook_c_factor: float = 10.0
    spook_tau: float = 2.0
    spook_sigma: str = "mls"
    spook_walls: str = "extrapolated"
    spook_p_tol: float = 1e-3
    spook_guard: float = 0.08

    def __post_init__(self):
        check_range("cg_fraction", self.cg_fraction, 0.0, 1.0, lo_open=True)
        check_range("vel_fraction", self.vel_fraction, 0.0, 1.0, lo_open=True)
        check_range("active_rel", self.active_rel, 0.0, 1.0, hi_open=True)
        check_range("drift_gain", self.drift_gain, 0.0, 2.0)
        check_range("drift_band", self.drift_band, 0.0, 1.0)
        check_range("proportion_max", self.proportion_max, 0.0)
        check_range("position_compliance", self.position_compliance, 0.0, 0.1)
        check_range("abar", self.abar, 0.0, 2.0, lo_open=True, hi_open=True)
        check_integer("npow_warm", self.npow_warm, 1, 100)
        check_integer("npow_cold", self.npow_cold, 1, 100)
        check_integer("osqp_max_n", self.osqp_max_n, 0, 10 ** 6)
        check_integer("schwarz_after", self.schwarz_after, 0, 10 ** 6)
        check_range("schwarz_block", self.schwarz_block, 1.0, 50.0)
        check_integer("schwarz_grids", self.schwarz_grids, 1, 2)
        check_integer("amg_rebuild_iters", self.amg_rebuild_iters, 1, 10 ** 6)
        check_range("spook_c_factor", self.spook_c_factor, 1.0, 1e4)
        check_range("spook_tau", self.spook_tau, 0.0, 100.0)
        SPOOK_TARGETS.check(self.spook_sigma)
        SPOOK_WALLS.check(self.spook_walls)
        check_range("spook_p_tol", self.spook_p_tol, 0.0, 1.0, lo_open=True)
        check_range("spook_guard", self.spook_guard, 0.0, 1.0, lo_open=True)

    @classmethod
    def names(cls):
        return tuple(f.name for f in dataclasses.fields(cls))


@dataclass(frozen=True)
class ConstrainedParams:
    """Scheme parameters (the figures behind the defaults: docs/decisions.md).

    cfl : flow Courant number in (0, 1]          dt : forced time step (s) or None (adaptive)
    tol : max |sigma| after the solve, [1e-12, 0.1]; default 1e-3 (the speed-against-error study)
    max_iter : Gauss-Newton iteration limit, 1 .. 1000
    cg_max_iter : inner CG / MPRGP iteration limit, 1 .. 10^6
    rho_err_bound : stop when max |rho/rho0 - 1| exceeds it, (0, 1]
    skin : Verlet skin as a fraction of the kernel support, [0, 1]
    order : row ordering at neighbour rebuilds (consph.schemes.base.ORDERINGS)
    velocity : a name of VELOCITY_MODES: "rattle" (projection, default) or "seed" (the seed's kick only)
    unilateral : None (auto: True iff the scene has FreeSurface), True (only with FreeSurface) or
        False (only without)
    qp_solver : a name of QP_SOLVERS ("auto": OSQP up to solver.osqp_max_n rows, MPRGP above)
    warm_start : warm-start the first position solve of a step from the previous step's increment
    compliance : [0, 0.1], eps_c / mean(diag A) of the velocity solve, on the total multiplier
    proximal : [0, 0.1], eps_p / mean(diag A) of the velocity solve, on its increment (one
        proximal-point iteration per step, Rockafellar 1976); default 3e-4
    precond : a name of PRECONDITIONERS for the equality solves ("auto": Jacobi, then additive
        Schwarz from a solve's solver.schwarz_after-th iteration; "amg" needs the extra ``amg``)
    av_speed : the speed c (m/s) of Monaghan's artificial viscosity where the scene declares
        ArtificialViscosity(alpha); None: 10 u_ref.  With c = c0_factor u_ref (from_case) it
        carries the numerical viscosity nu = alpha c h / (2 (d + 2)) of WCSPH (Monaghan 1992, Eq. 4.2)
    surface_deficit : None (default: with a free surface every row is unilateral) or (0, 1]: a fluid
        row is unilateral only where sigma < -surface_deficit, an equality inside the fluid
    formulation : a name of FORMULATIONS: "projection" (default), "stabilised" or "spook" (its settings:
        SolverParams.spook_c_factor, spook_tau, spook_guard)
    stab_eps : (0, 1], the weight of the compact Laplacian in the stabilised velocity solve (1: c L alone)
    solver : SolverParams
    """
    cfl: float = 0.25
    dt: float | None = None
    tol: float = 1e-3
    max_iter: int = 20
    cg_max_iter: int = 5000
    rho_err_bound: float = 0.1
    skin: float = 0.3
    order: str = "scene"
    velocity: str = "rattle"
    unilateral: bool | None = None
    qp_solver: str = "auto"
    warm_start: bool = True
    surface_deficit: float | None = None
    compliance: float = 1e-6
    proximal: float = 3e-4
    precond: str = "auto"
    av_speed: float | None = None
    formulation: str = "projection"
    stab_eps: float = 0.5
    solver: SolverParams = field(default_factory=SolverParams)

    def __post_init__(self):
        check_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        if self.dt is not None:
            check_range("dt", self.dt, 0.0, lo_open=True)
        check_range("tol", self.tol, 1e-12, 0.1)
        check_integer("max_iter", self.max_iter, 1, 1000)
        check_integer("cg_max_iter", self.cg_max_iter, 1, 10 ** 6)
        check_range("rho_err_bound", self.rho_err_bound, 0.0, 1.0, lo_open=True)
        check_range("skin", self.skin, 0.0, 1.0)
        ORDERINGS.check(self.order)
        if self.surface_deficit is not None:
            check_range("surface_deficit", self.surface_deficit, 0.0, 1.0, lo_open=True)
        VELOCITY_MODES.check(self.velocity)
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
        FORMULATIONS.check(self.formulation)
        check_range("stab_eps", self.stab_eps, 0.0, 1.0, lo_open=True)
        if self.formulation != "projection" and self.velocity != "rattle":
            raise ParameterError("formulation", self.formulation, "projection with velocity = seed (the other "
                                 "formulations replace the velocity projection)")
        PRECONDITIONERS.check(self.precond)
        if self.precond == "amg":
            from consph.schemes.constrained.precond import require_pyamg
            require_pyamg()
        QP_SOLVERS.check(self.qp_solver)
        if not isinstance(self.solver, SolverParams):
            raise ParameterError("solver", self.solver, "a SolverParams")
