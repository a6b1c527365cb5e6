"""One registry mechanism for every variant chosen by name (kernels, cases, schemes, solvers, preconditioners).

A :class:`Registry` maps names to objects and refuses an unknown name with a
:class:`~consph.errors.ParameterError` that names the parameter and lists the known names
(PyFR's ``subclass_where``, SPlisHSPlasH's method registration).  An entry may be
registered lazily as ``"module:attribute"``, imported on first use, so that a WCSPH run
never imports the constrained scheme.
"""
import importlib

from .errors import ParameterError


class Registry(dict):
    """name -> object; ``kind`` is the parameter name an unknown name is reported under."""

    def __init__(self, kind, entries=()):
        super().__init__()
        self.kind = kind
        for name, obj in dict(entries).items():
            self.register(name, obj)

    def register(self, name, obj=None):
        """Register ``obj`` under ``name``; without ``obj``, a decorator.  A string "module:attr" is lazy."""
        if obj is None:
            def deco(o):
                self.register(name, o)
                return o
            return deco
        if name in self.keys():
            raise ValueError(f"{self.kind} {name!r} registered twice")
        dict.__setitem__(self, name, obj)
        return obj

    def __getitem__(self, name):
        if name not in self.keys():
            raise ParameterError(self.kind, name, "one of " + ", ".join(self.keys()))
        obj = dict.__getitem__(self, name)
        if isinstance(obj, str) and ":" in obj:
            module, attr = obj.split(":")
            obj = getattr(importlib.import_module(module), attr)
            dict.__setitem__(self, name, obj)
        return obj

    get = __getitem__

    def check(self, name):
        """``name`` if registered, else ParameterError (does not import a lazy entry)."""
        if name not in self.keys():
            raise ParameterError(self.kind, name, "one of " + ", ".join(self.keys()))
        return name

    def values(self):
        return [self[k] for k in self.keys()]

    def items(self):
        return [(k, self[k]) for k in self.keys()]

    def names(self):
        return tuple(self.keys())
