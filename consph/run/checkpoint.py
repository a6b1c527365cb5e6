"""Checkpoints: everything a step reads, written atomically, so a restart continues bit for bit.

A checkpoint is one ``.npz`` in ``DIR/checkpoints/`` (docs/conventions.md), named by the
step count, holding

- the scheme's state, :meth:`consph.schemes.base.Scheme.state` (arrays in the archive,
  scalars and dicts in the JSON header), including the neighbour lists' build history: the
  CSR order, and with it the rounding of every neighbour sum, is a function of the
  positions at the last build;
- the time loop of :mod:`consph.run.simulate` (output-time index, dts, timeseries rows,
  snapshots, VTU series, measured errors, wall time) and the resolved run parameters
  (case, scheme, resolution, overrides, t_end), so ``consph restart DIR`` needs
  nothing else.

Nothing is drawn at random after the scene is built (the viscous eigenvalue's power
iteration uses a fixed seed at construction), so there is no random state to save.

Writes are atomic: a temporary file in the same directory, flushed and fsynced, then
``os.replace``; the last :data:`KEEP` checkpoints are kept.  A SHA-256 of the
contents, stored inside, is checked on loading, so a file damaged after the rename
is detected too, and :func:`latest` falls back to the previous checkpoint.
"""
import glob
import hashlib
import json
import os
import sys

import numpy as np

from consph.errors import ParameterError
from consph.schemes.base import in_scene_order

FORMAT = 3          # 3: with the rows' permanent ids (2: the Scheme interface's names, 1: attribute lists)
KEEP = 2
SUBDIR = "checkpoints"
# per-row arrays the scene rebuilds identically: a restart checks them, in the scene's order (ids), against the saved
STATIC_CHECKED = ("m", "kind")


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be written or read back (missing attribute, damaged file)."""


def _plain(o):
    """JSON-able copy of a scalar / dict / list (numpy scalars to Python; floats keep every bit via repr)."""
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, np.generic):
        return o.item()
    if o is None or isinstance(o, (bool, int, float, str)):
        return o
    raise CheckpointError(f"cannot store {type(o).__name__} in a checkpoint header")


def capture(sim):
    """The scheme's state (consph.schemes.base.Scheme.state): (arrays name -> ndarray, header name -> JSON-able)."""
    arrays, header = {}, {}
    state = dict(sim.state(), **{name: getattr(sim, name) for name in STATIC_CHECKED})
    for name, val in state.items():
        if isinstance(val, np.ndarray):
            arrays["sim__" + name] = val
        elif val is not None:
            header[name] = _plain(val)
    return arrays, header


def restore(sim, arrays, header):
    """Put a captured state back into a freshly built scheme of the same scene, in place."""
    ids = arrays["sim__ids"]
    for name in STATIC_CHECKED:
        have, saved = sim.original_order(getattr(sim, name)), arrays["sim__" + name]
        if have.shape != saved.shape or saved.shape[:1] != ids.shape or \
                not np.array_equal(have, in_scene_order(saved, ids)):
            raise CheckpointError(f"the rebuilt scene differs from the checkpoint's ({name} of the particles)")
    state = {}
    for name in sim.state():
        if "sim__" + name in arrays:
            state[name] = arrays["sim__" + name]
        elif name in header:
            state[name] = header[name]
        elif name == "neighbours.x0":
            state[name] = None                    # no build yet
        else:
            raise CheckpointError(f"the checkpoint holds no {name!r}")
    try:
        sim.restore(state)
    except ValueError as exc:
        raise CheckpointError(str(exc)) from None


# ----------------------------------------------------------------------------- files
def _digest(meta_bytes, arrays):
    h = hashlib.sha256(meta_bytes)
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def path_of(directory, n_steps):
    return os.path.join(directory, SUBDIR, f"ckpt_{int(n_steps):09d}.npz")


def write(directory, arrays, meta, keep=KEEP, _fail_after=None):
    """Write a checkpoint of step ``meta['n_steps']`` atomically into directory/checkpoints; returns its path.

    ``_fail_after`` (tests only): raise after that many bytes, as a process killed mid-write would stop.
    """
    d = os.path.join(directory, SUBDIR)
    os.makedirs(d, exist_ok=True)
    final = path_of(directory, meta["n_steps"])
    meta_bytes = json.dumps(_plain(dict(meta, format=FORMAT))).encode()
    payload = dict(arrays, __meta=np.frombuffer(meta_bytes, dtype=np.uint8))
    payload["__sha256"] = np.frombuffer(_digest(meta_bytes, arrays).encode(), dtype=np.uint8)
    tmp = os.path.join(d, f".{os.path.basename(final)}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            target = fh if _fail_after is None else _Breaking(fh, _fail_after)
            np.savez(target, **payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        if _fail_after is None and os.path.exists(tmp):
            os.remove(tmp)
        raise
    try:                                          # make the rename itself durable
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
    for old in sorted(glob.glob(os.path.join(d, "ckpt_*.npz")))[:-keep]:
        os.remove(old)
    for stale in glob.glob(os.path.join(d, ".ckpt_*.tmp")):   # left by a killed writer
        if stale != tmp:
            os.remove(stale)
    return final


class _Breaking:
    """A file wrapper that raises after ``limit`` bytes (simulates a kill during a write)."""

    def __init__(self, fh, limit):
        self.fh, self.left = fh, int(limit)

    def write(self, b):
        if len(b) > self.left:
            self.fh.write(bytes(b[:self.left]))
            self.fh.flush()
            raise KeyboardInterrupt("simulated kill during a checkpoint write")
        self.left -= len(b)
        return self.fh.write(b)

    def __getattr__(self, name):
        return getattr(self.fh, name)


def load(path):
    """(arrays, meta) of one checkpoint file; CheckpointError if it is damaged."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta_bytes = arrays.pop("__meta").tobytes()
        sha = arrays.pop("__sha256").tobytes().decode()
        meta = json.loads(meta_bytes)
    except Exception as exc:                      # truncated zip, bad CRC, missing member, bad JSON
        raise CheckpointError(f"damaged checkpoint {path}: {type(exc).__name__}: {exc}") from None
    if _digest(meta_bytes, arrays) != sha:
        raise CheckpointError(f"damaged checkpoint {path}: checksum mismatch")
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} has format {meta.get('format')!r}, this consph reads {FORMAT}")
    return arrays, meta


def available(directory):
    """Checkpoint files of a run directory, newest first."""
    return sorted(glob.glob(os.path.join(directory, SUBDIR, "ckpt_*.npz")), reverse=True)


def latest(directory):
    """(arrays, meta, path) of the newest intact checkpoint of a run; damaged newer ones are skipped with a warning."""
    files = available(directory)
    if not files:
        raise ParameterError("DIR", directory, f"a run directory with checkpoints in DIR/{SUBDIR}/ "
                                               "(run with --checkpoint-every K)")
    problems = []
    for f in files:
        try:
            arrays, meta = load(f)
            for p in problems:
                print(f"consph: warning: {p}; restarting from {os.path.basename(f)}", file=sys.stderr)
            return arrays, meta, f
        except CheckpointError as exc:
            problems.append(str(exc))
    raise ParameterError("DIR", directory, "a readable checkpoint; all are damaged: " + "; ".join(problems))
