"""Time-integration schemes behind one interface (:class:`consph.schemes.base.Scheme`), chosen by name."""
from consph.registry import Registry

SCHEMES = Registry("scheme", {
    "wcsph": "consph.schemes.wcsph:WCSPH",
    "constrained": "consph.schemes.constrained.base:Constrained",   # lazy: WCSPH runs never import it
})


def get_scheme(name):
    """The scheme class registered as ``name``; ParameterError naming 'scheme' for an unknown one."""
    return SCHEMES[name]
