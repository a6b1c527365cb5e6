"""Numba compilation time over a run, apart from the time spent stepping.

numba broadcasts a ``"numba:compile"`` event (numba.core.event) around every real
compilation of a dispatcher for one signature; loading a function from the on-disk
cache (``cache=True``) fires no such event.  A jitted function that calls another
dispatcher compiles that callee while it is typed, inside its own event, so the
events nest: :class:`CompileTimer` sums only the outermost ones, which gives the
wall time spent compiling without double counting.

numba has no event for a cache load.  It does broadcast ``"numba:compiler_lock"``
each time its global compiler lock is taken, and a dispatcher takes that lock for
the whole of ``Dispatcher.compile`` (the cache lookup and load included).  The timer
therefore reports, as ``cache_seconds``/``cache_count``, the outermost compiler-lock
sections inside which no compilation started: in a run these are the cache loads
(index lookup, reading the object code, linking it), plus a few one-off
initialisations of numba itself, which hold the same lock.  ``lock_seconds`` is all
the time the lock was held (outermost sections), compilations included: the whole
JIT overhead.  It is worth reporting too, because numba's first lookup in a process
(cache hit or miss) runs ``targetctx.refresh()``, which imports numba's lazily loaded
typing/lowering registries -- about 1 s on this machine, inside the lock but before
the ``numba:compile`` event, so in a run that compiles it is in neither ``seconds``
nor ``cache_seconds``.  (``@cfunc`` and ``@vectorize`` compilations hold the lock
without a ``numba:compile`` event, so they would count as cache loads; consph has
none.)

Usage::

    from consph.run.jit import CompileTimer

    with CompileTimer() as jit:
        ...                                  # build the scene, step
    jit.seconds, jit.count                   # outermost compile wall time (s), how many
    jit.functions                            # [(qualified name, s), ...] largest first
    jit.cache_seconds, jit.cache_count       # see above
    jit.as_dict()                            # the same, for metrics.json

``start()``/``stop()`` do the same as the ``with`` block; the figures can be read
while the timer runs (e.g. at a checkpoint).  Compilations in several threads are
timed per thread (numba compiles under one global lock, so they do not overlap in
practice; a thread's lock section starts when it asks for the lock, so a wait for
another thread's compilation would count in its ``lock_seconds``).  The listeners cost nothing outside compilations.
"""
import threading
import time

from numba.core import event as _ev

__all__ = ["CompileTimer"]

from consph import jitclock  # noqa: E402

COMPILE = "numba:compile"
LOCK = "numba:compiler_lock"


def _qualname(data):
    """``module.qualname`` of the dispatcher in a numba:compile event's data."""
    disp = (data or {}).get("dispatcher") if isinstance(data, dict) else None
    func = getattr(disp, "py_func", None)
    if func is None:
        return repr(disp)
    return f"{getattr(func, '__module__', None) or '?'}.{getattr(func, '__qualname__', func.__name__)}"


class _Listener(_ev.Listener):
    """Forwards one event kind's start/end to a CompileTimer method pair."""

    def __init__(self, on_start, on_end):
        self._start, self._end = on_start, on_end

    def on_start(self, event):
        self._start(event)

    def on_end(self, event):
        self._end(event)


class CompileTimer:
    """Time numba compilations (outermost only) and cache loads while active.

    Attributes (read at any time):

    - ``seconds``: wall time of the outermost compilations, summed (s)
    - ``count``: number of outermost compilations (one per dispatcher and signature)
    - ``functions``: ``[(qualified name, seconds), ...]`` of the outermost
      compilations per function (its callees' compilation included), largest first,
      at most ``top`` entries
    - ``cache_seconds``, ``cache_count``: outermost compiler-lock sections with no
      compilation inside -- loads from numba's disk cache (see the module docstring)
    - ``lock_seconds``: all the time numba held its compiler lock (outermost sections):
      compilations, cache loads and numba's own lazy initialisation; this is the whole
      JIT overhead of the run, ``seconds`` and ``cache_seconds`` are parts of it
    """

    def __init__(self, top=20):
        self.top = top
        self._mutex = threading.Lock()
        self._local = threading.local()
        self._listeners = ((COMPILE, _Listener(self._compile_start, self._compile_end)),
                           (LOCK, _Listener(self._lock_start, self._lock_end)))
        self._active = False
        self.reset()

    # --- control ---------------------------------------------------------------
    def reset(self):
        """Forget what was measured (the timer keeps running if it is started)."""
        with self._mutex:
            self.seconds = 0.0
            self.count = 0
            self.cache_seconds = 0.0
            self.cache_count = 0
            self.lock_seconds = 0.0
            self._per_function = {}

    def start(self):
        if not self._active:
            for kind, listener in self._listeners:
                _ev.register(kind, listener)
            self._active = True
        return self

    def stop(self):
        if self._active:
            for kind, listener in self._listeners:
                _ev.unregister(kind, listener)
            self._active = False
        return self

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False

    @property
    def active(self):
        return self._active

    # --- results ---------------------------------------------------------------
    @property
    def functions(self):
        with self._mutex:
            items = sorted(self._per_function.items(), key=lambda kv: kv[1], reverse=True)
        return items[:self.top] if self.top else items

    def as_dict(self):
        """The figures for metrics.json (seconds rounded to the microsecond)."""
        return dict(compile_time_s=round(self.seconds, 6), n_compilations=self.count,
                    cache_load_time_s=round(self.cache_seconds, 6), n_cache_loads=self.cache_count,
                    jit_time_s=round(self.lock_seconds, 6),
                    compile_top=[[name, round(s, 6)] for name, s in self.functions])

    def __repr__(self):
        return (f"CompileTimer(seconds={self.seconds:.3f}, count={self.count}, "
                f"cache_seconds={self.cache_seconds:.3f}, cache_count={self.cache_count}, "
                f"lock_seconds={self.lock_seconds:.3f})")

    # --- per-thread state --------------------------------------------------------
    def _state(self):
        s = self._local
        if not hasattr(s, "depth"):
            s.depth = 0          # numba:compile nesting
            s.t0 = 0.0
            s.name = None
            s.lock_depth = 0     # numba:compiler_lock nesting (an RLock: re-entered while compiling)
            s.lock_t0 = 0.0
            s.compiled = False   # a compilation started inside the current outermost lock section
        return s

    def _compile_start(self, event):
        s = self._state()
        if s.depth == 0:
            s.t0 = time.perf_counter()
            s.name = _qualname(event.data)
        s.depth += 1
        s.compiled = True

    def _compile_end(self, event):
        s = self._state()
        if s.depth == 0:         # started before the timer was
            return
        s.depth -= 1
        if s.depth == 0:
            dt = time.perf_counter() - s.t0
            with self._mutex:
                self.seconds += dt
                self.count += 1
                self._per_function[s.name] = self._per_function.get(s.name, 0.0) + dt

    def _lock_start(self, event):
        s = self._state()
        if s.lock_depth == 0:
            s.lock_t0 = time.perf_counter()
            s.compiled = s.depth > 0
        s.lock_depth += 1

    def _lock_end(self, event):
        s = self._state()
        if s.lock_depth == 0:
            return
        s.lock_depth -= 1
        if s.lock_depth == 0:
            dt = time.perf_counter() - s.lock_t0
            jitclock.add(dt)
            with self._mutex:
                self.lock_seconds += dt
                if not s.compiled:
                    self.cache_seconds += dt
                    self.cache_count += 1
