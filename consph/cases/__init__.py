"""Registry of cases: ``CASES[name]`` is a :class:`~consph.cases.base.Case`."""
from ..errors import ParameterError
from .channel import Couette, Poiseuille
from .dambreak import FrontPreset, ImpactPreset

CASES = {c.name: c for c in (Poiseuille(), Couette(), FrontPreset(), ImpactPreset())}


def get_case(name):
    try:
        return CASES[name]
    except KeyError:
        raise ParameterError("case", name, "one of " + ", ".join(CASES)) from None
