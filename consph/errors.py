"""Exceptions: bad input (exit status 2) and failed runs (exit status 1)."""


class ParameterError(ValueError):
    """A parameter outside its allowed range; the message names name, value and range."""

    def __init__(self, name, value, allowed):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"parameter '{name}' = {value!r} is invalid: allowed {allowed}")

    def __reduce__(self):
        # rebuilt from its three fields: it crosses process boundaries (a sweep's workers, Dask, MPI)
        return type(self), (self.name, self.value, self.allowed)


class RunFailed(RuntimeError):
    """A run that blew up or whose solver diverged; carries a diagnostic dict."""

    def __init__(self, check, step, t, particle=None, detail="", remedy=""):
        self.diagnostic = dict(check=check, step=int(step), t=float(t),
                               particle=None if particle is None else int(particle),
                               detail=detail, remedy=remedy)
        where = "" if particle is None else f", worst particle {particle}"
        super().__init__(f"run failed ({check}) at step {step}, t = {t:.6g} s{where}: {detail}"
                         + (f"; remedy: {remedy}" if remedy else ""))

    def __reduce__(self):
        d = self.diagnostic
        return type(self), (d["check"], d["step"], d["t"], d["particle"], d["detail"], d["remedy"])


def check_range(name, value, lo=None, hi=None, lo_open=False, hi_open=False):
    """Raise ParameterError unless lo <(=) value <(=) hi; return the value."""
    import math
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        left = "" if lo is None else f"{'>' if lo_open else '>='} {lo}"
        right = "" if hi is None else f"{'<' if hi_open else '<='} {hi}"
        bounds = " and ".join(x for x in (left, right) if x)
        finite = isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isfinite(value)
        raise ParameterError(name, value, (f"finite, {bounds}" if finite else bounds) if bounds else "a finite number")
    return value


def check_integer(name, value, lo=None, hi=None):
    """check_range, and ParameterError unless the value is a whole number; return it."""
    check_range(name, value, lo, hi)
    if int(value) != value:
        raise ParameterError(name, value, "an integer")
    return value


class RunInterrupted(RuntimeError):
    """A run stopped by SIGINT or SIGTERM at the end of a step, its outputs and a checkpoint written (exit 130)."""

    def __init__(self, signal_name, step, t, out):
        self.signal_name, self.step, self.t, self.out = signal_name, int(step), float(t), out
        super().__init__(f"interrupted ({signal_name}) after step {step}, t = {t:.6g} s: outputs and a checkpoint "
                         f"written to {out}; continue with: consph restart {out}")

    def __reduce__(self):
        return type(self), (self.signal_name, self.step, self.t, self.out)
