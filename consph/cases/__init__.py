"""Registry of cases: ``CASES[name]`` is a :class:`~consph.cases.base.Case`."""
from consph.errors import ParameterError
from consph.cases.channel import Couette, Poiseuille
from consph.cases.dambreak import FrontPreset, ImpactPreset
from consph.cases.tank import Hydrostatic, StillWaterPerturbed
from consph.cases.taylorgreen import TaylorGreen

CASES = {c.name: c for c in (Poiseuille(), Couette(), FrontPreset(), ImpactPreset(), TaylorGreen(),
                             Hydrostatic(), StillWaterPerturbed())}


def get_case(name):
    try:
        return CASES[name]
    except KeyError:
        raise ParameterError("case", name, "one of " + ", ".join(CASES)) from None
