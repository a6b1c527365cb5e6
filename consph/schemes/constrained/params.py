"""Parameters of the constrained scheme, frozen and validated at construction, each declared once.

:class:`ConstrainedOptions` holds the scheme's own ``--set`` names (the cases compose them:
consph.cases.base.CaseParams); :class:`ConstrainedParams` adds those every scheme takes
(consph.schemes.params.StepParams) and the API-only ones.  The resolved values go into metrics.json;
the figures behind each default are in docs/decisions.md, and :data:`RETIRED` names the settings
that measured not to pay, with the record of each ('Constrained settings: kept and retired').
"""
from dataclasses import dataclass

from consph.errors import ParameterError, check_integer, check_range
from consph.registry import Registry
from consph.schemes.constrained import FORMULATIONS
from consph.schemes.params import StepParams

VELOCITY_MODES = Registry("velocity", {
    "rattle": "the velocity projection J v'' = 0 (default)",
    "seed": "the seed notes' kick v' = v + (2/dt) Omega lam only",
})
# lazy: importing the parameters does not import the jitted solvers
QP_SOLVERS = Registry("qp_solver", {
    "auto": "consph.schemes.constrained.qp:AutoQP",
    "osqp": "consph.schemes.constrained.qp:OSQPQP",
    "mprgp": "consph.schemes.constrained.qp:MPRGPQP",
})
PRECONDITIONERS = Registry("precond", {
    "auto": "consph.schemes.constrained.preconditioners:AutoPrecond",
    "jacobi": "consph.schemes.constrained.preconditioners:JacobiPrecond",
    "schwarz": "consph.schemes.constrained.preconditioners:SchwarzPrecond",
})

# the SPOOK formulation's wall rows (consph.schemes.constrained.spook)
SPOOK_WALLS = Registry("spook_walls", {
    "constraints": "with a free surface the wall rows carry unilateral constraints of their own (as projection)",
    "extrapolated": "the wall multipliers from the fluid's pressure (Adami et al. 2012, Eq. 27), the fluid rows alone solved",
})

# the fluid's constraint rows in a scene with a free surface (consph.schemes.constrained.base, 'Rows by place')
SURFACE_ROWS = Registry("surface_rows", {
    "all": "every fluid row unilateral (default; it clips tension everywhere)",
    "place": "rows by place: surface rows (consph.sph.surface's flag) unilateral, the others equalities, their "
             "kernel-tail deficit kept as the target (the rotating patch's default)",
})

# retired settings and option values: name -> (what it is fixed at, the record in docs/decisions.md)
RETIRED = {
    "stab_eps": ("removed with formulation=stabilised", "Stabilised velocity solve"),
    "formulation=stabilised": ("removed", "Stabilised velocity solve"),
    "precond=amg": ("removed", "Preconditioners: Schwarz, Jacobi, AMG"),
    "amg_rebuild_iters": ("removed with precond=amg", "Preconditioners: Schwarz, Jacobi, AMG"),
    "active_rel": ("fixed at 1e-8", "Constrained settings: kept and retired"),
    "drift_band": ("fixed at 0.5", "The drift term"),
    "proportion_max": ("fixed at 1", "Max-norm proportioning (proportion_max)"),
    "position_compliance": ("fixed at 1e-6", "Compliance"),
    "abar": ("fixed at 1.9", "MPRGP expansion step (abar)"),
    "npow_warm": ("fixed at 1", "MPRGP increment form and power iteration (npow_warm, npow_cold)"),
    "npow_cold": ("fixed at 5", "MPRGP increment form and power iteration (npow_warm, npow_cold)"),
    "osqp_max_n": ("fixed at 100", "OSQP threshold (osqp_max_n)"),
    "schwarz_after": ("fixed at 20", "Schwarz per step, after schwarz_after iterations"),
    "schwarz_block": ("fixed at 6", "Schwarz block size and grids"),
    "schwarz_grids": ("fixed at 2", "Schwarz block size and grids"),
    "spook_sigma": ("fixed at mls", "One compliant, relaxed velocity-level solve per step (`--set formulation=spook`)"),
    "spook_p_tol": ("fixed at 1e-3", "One compliant, relaxed velocity-level solve per step (`--set formulation=spook`)"),
    "surface_deficit": ("removed: surface_rows = place sets the rows by the detected surface",
                        "Rows by place and the artificial stress"),
    "spook_guard": ("fixed at 0.08", "One compliant, relaxed velocity-level solve per step (`--set formulation=spook`)"),
}


def refuse_retired(name, value, registry=None):
    """ParameterError, in one line naming its record, for a retired setting or a retired value of the option
    ``registry`` (else nothing)."""
    key = name if name in RETIRED else f"{name}={value}"
    if key in RETIRED:
        fixed, record = RETIRED[key]
        why = f"retired, {fixed} (docs/decisions.md, '{record}')"
        raise ParameterError(name, value, f"no value: {name} is {why}" if registry is None else
                             f"one of {', '.join(registry.names())}: {value} is {why}")


@dataclass(frozen=True, kw_only=True)
class ConstrainedOptions:
    """The constrained scheme's ``--set`` names (dimensionless unless stated).

    tol : max |sigma| after the position solve, [1e-12, 0.1]; default 1e-3 (the speed-against-error study)
    max_iter : Gauss-Newton iteration limit of the position projection, 1 .. 1000
    velocity : a name of VELOCITY_MODES: "rattle" (projection, default) or "seed" (the seed's kick only)
    qp_solver : a name of QP_SOLVERS for unilateral rows ("auto": OSQP up to 100 rows, MPRGP above)
    precond : a name of PRECONDITIONERS for the equality solves ("auto": Jacobi, then additive Schwarz
        from a solve's 20th iteration)
    compliance : [0, 0.1], eps_c / mean(diag A) of the velocity solve, on the total multiplier
    proximal : [0, 0.1], eps_p / mean(diag A) of the velocity solve, on its increment (one
        proximal-point iteration per step, Rockafellar 1976); default 3e-4
    formulation : a name of consph.schemes.constrained.FORMULATIONS ("df_lps", default by issue 30's rule; "projection", the
        seed's literal form; "spook"; "df", "df_trapezoidal")
    cg_fraction : (0, 1], the inner position solves stop at max |linear residual| <= cg_fraction tol
    vel_fraction : (0, 1], the velocity solve's tolerance on (dt/2) |J v''| is vel_fraction tol
    drift_gain : [0, 2], the fraction of a compression beyond tol / 2 that the unilateral velocity solve
        removes in one step (a deadband Baumgarte / SPOOK drift term; 0: J v'' <= 0 there)
    spook_c_factor : [1, 10^4], formulation "spook": the equivalent sound speed c_eq = spook_c_factor u_ref
        of the compliance eps = 1 / (m c_eq^2) (1/J): the multipliers' stiffness is a Tait EOS's at c_eq
    spook_tau : [0, 100], formulation "spook": the relaxation time of a constraint violation, in steps
    spook_walls : formulation "spook": a name of SPOOK_WALLS, how the walls carry pressure ("extrapolated",
        default: lam_w from the Adami et al. 2012 extrapolation of the fluid pressure, the fluid rows alone
        solved; "constraints": with a free surface the wall rows are constraint rows, as in projection,
        the one setting that took spook past the 3D dam break's wall-penetration check, at 3x the step cost)
    df_tol : [0, 0.1], formulations "df", "df_trapezoidal" and "df_lps": the density solve stops at a mean predicted
        compression <= df_tol (DFSPH's default 0.01 %: 1e-4), the divergence solve at a mean dt (J v)^+ <= 10 df_tol
        (DFSPH's ratio of its two defaults)
    """
    tol: float = 1e-3
    max_iter: int = 20
    velocity: str = "rattle"
    qp_solver: str = "auto"
    precond: str = "auto"
    compliance: float = 1e-6
    proximal: float = 3e-4
    formulation: str = "df_lps"
    cg_fraction: float = 0.25
    vel_fraction: float = 0.1
    drift_gain: float = 1.0
    spook_c_factor: float = 10.0
    spook_tau: float = 2.0
    spook_walls: str = "extrapolated"
    df_tol: float = 1e-4

    def __post_init__(self):
        check_range("tol", self.tol, 1e-12, 0.1)
        check_integer("max_iter", self.max_iter, 1, 1000)
        VELOCITY_MODES.check(self.velocity)
        for name, reg in (("qp_solver", QP_SOLVERS), ("precond", PRECONDITIONERS), ("formulation", FORMULATIONS)):
            refuse_retired(name, getattr(self, name), reg)
            reg.check(getattr(self, name))
        check_range("compliance", self.compliance, 0.0, 0.1)
        check_range("proximal", self.proximal, 0.0, 0.1)
        if self.compliance == 0.0 and self.proximal == 0.0:
            # wall rows whose kernels reach no fluid have a zero diagonal: the velocity solve needs one of the two
            raise ParameterError("compliance", self.compliance, "> 0 when proximal = 0 (the velocity solve needs a "
                                 "regularisation: constraint rows without moving neighbours have a zero diagonal)")
        if self.formulation != "projection" and self.velocity != "rattle":
            raise ParameterError("velocity", self.velocity, f"rattle with formulation = {self.formulation} (seed is the "
                                 "projection formulation's kick: set formulation=projection as well; the other "
                                 "formulations replace the velocity projection)")
        check_range("cg_fraction", self.cg_fraction, 0.0, 1.0, lo_open=True)
        check_range("vel_fraction", self.vel_fraction, 0.0, 1.0, lo_open=True)
        check_range("drift_gain", self.drift_gain, 0.0, 2.0)
        check_range("spook_c_factor", self.spook_c_factor, 1.0, 1e4)
        check_range("spook_tau", self.spook_tau, 0.0, 100.0)
        SPOOK_WALLS.check(self.spook_walls)
        check_range("df_tol", self.df_tol, 0.0, 0.1)


@dataclass(frozen=True, kw_only=True)
class ConstrainedParams(StepParams, ConstrainedOptions):
    """Scheme parameters: StepParams (cfl, the flow Courant number; dt, rho_err_bound, order), the
    ConstrainedOptions, and

    skin : Verlet skin as a fraction of the kernel support, [0, 1]
    cg_max_iter : inner CG / MPRGP iteration limit, 1 .. 10^6
    warm_start : warm-start the first position solve of a step from the previous step's increment
    unilateral : None (auto: True iff the scene has FreeSurface), True (only with FreeSurface) or
        False (only without)
    surface_rows : a name of SURFACE_ROWS, the fluid's rows with a free surface, in every formulation: "all" (default)
        unilateral everywhere; "place" unilateral at the detected surface (Marrone et al. 2010), equalities inside,
        where the liquid may hold tension (as the default it fails the still columns' tests: docs/decisions.md, 'Rows
        by place and the artificial stress'); API-only, and the rotating patch's own parameter
    av_speed : the speed c (m/s) of Monaghan's artificial viscosity where the scene declares
        ArtificialViscosity(alpha); None: 10 u_ref.  With c = c0_factor u_ref (from_case) it
        carries the numerical viscosity nu = alpha c h / (2 (d + 2)) of WCSPH (Monaghan 1992, Eq. 4.2)
    """
    skin: float = 0.3
    cg_max_iter: int = 5000
    warm_start: bool = True
    unilateral: bool | None = None
    surface_rows: str = "all"
    av_speed: float | None = None

    def __post_init__(self):
        StepParams.__post_init__(self)
        ConstrainedOptions.__post_init__(self)
        check_range("skin", self.skin, 0.0, 1.0)
        check_integer("cg_max_iter", self.cg_max_iter, 1, 10 ** 6)
        if self.unilateral not in (None, True, False):
            raise ParameterError("unilateral", self.unilateral, "None, True or False")
        SURFACE_ROWS.check(self.surface_rows)
        if self.av_speed is not None:
            check_range("av_speed", self.av_speed, 0.0, lo_open=True)
