"""The parameters every scheme takes: declared once here, composed by each scheme's parameters
(consph.schemes.wcsph.WCSPHParams, consph.schemes.constrained.params.ConstrainedParams) and by the
cases' (consph.cases.base.CaseParams), which hand them to a scheme by name (:func:`by_name`)."""
import dataclasses
from dataclasses import dataclass

from consph.errors import check_range
from consph.schemes.base import ORDERINGS


@dataclass(frozen=True, kw_only=True)
class StepParams:
    """cfl : Courant number in (0, 1] (WCSPH: acoustic, on c0 + |v|; constrained: on the flow speed)
    dt : forced time step (s) or None (adaptive: the smallest limit of consph.schemes.timestep)
    rho_err_bound : stop when max |rho/rho0 - 1| exceeds it, (0, 1]
    order : row ordering at neighbour rebuilds (consph.schemes.base.ORDERINGS)
    """
    cfl: float = 0.25
    dt: float | None = None
    rho_err_bound: float = 0.1
    order: str = "scene"

    def __post_init__(self):
        check_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        if self.dt is not None:
            check_range("dt", self.dt, 0.0, lo_open=True)
        check_range("rho_err_bound", self.rho_err_bound, 0.0, 1.0, lo_open=True)
        ORDERINGS.check(self.order)


def by_name(source, *classes):
    """{field: value} of ``source`` (an object with those attributes) for every field of ``classes``."""
    return {f.name: getattr(source, f.name) for c in classes for f in dataclasses.fields(c)}
