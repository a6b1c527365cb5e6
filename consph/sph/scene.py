"""A scene: particles, domain, kernel and the physics terms it declares.

Only the declared terms are compiled into RATES (see :mod:`consph.sph.rates`): a
periodic channel declares no gravity, no free surface and pays for neither.

Example (a 2D column in a box, in the README)::

    from consph.sph import scene as sc
    b = sc.SceneBuilder(dim=2, dx=0.01, rho0=1000.0)
    b.add_block([0, 0], [0.2, 0.4])
    b.add_wall_box([0, 0], [0.6, 0.5], layers=3)        # walls around the tank
    s = b.build(box=([-0.03, -0.03], [0.63, 0.6]), periodic=(False, False),
                terms=[sc.Gravity((0, -9.81)), sc.Viscosity(1e-6), sc.Walls(), sc.FreeSurface()],
                h_factor=1.3, kernel="cubic_spline", u_ref=2.0)
"""
from collections import namedtuple
import math
from dataclasses import dataclass, field

import numpy as np

from consph.errors import ParameterError, check_integer, check_range
from consph.sph.kernels import Kernel, get_kernel, w_q
from consph.sph.motion import Body, check_motion
from consph.sph.neighbours import Box, build, images
from consph.sph.particles import FLUID, MOVING_WALL, WALL, Particles, lattice, polyline_layers
from consph.sph.terms import (TERMS, ArtificialViscosity, BodyForce, DensityDiffusion, FreeSurface,  # noqa: F401
                              Gravity, Shifting, Viscosity, WallRepulsion, Walls)


PairSpace = namedtuple("PairSpace", ("kid", "h", "support", "lo", "length", "periodic", "tag", "images"))
PairSpace.__doc__ = """What every pair loop needs besides the particles: kernel id, smoothing length h (m),
support (units of h), the domain's lower corner, lengths (m) and periodic flags (dim,); and the two as
jitted loops take them, compiled in: the kernel's ``tag`` (consph.sph.kernels.Kernel.tag) and the box's
``images`` (consph.sph.neighbours.images)."""


@dataclass(frozen=True)
class Scene:
    """Everything a scheme needs to know about a problem.

    particles : Particles  initial state, fluid first
    box : Box              domain and periodic axes
    dx, h : float          lattice spacing and smoothing length (m)
    kernel : Kernel        from consph.sph.kernels.KERNELS
    rho0 : float           rest density (kg/m^3)
    u_ref : float          reference velocity of the flow (m/s)
    terms : tuple          declared physics terms (instances of TERMS)
    bodies : tuple         wall bodies with a prescribed motion (consph.sph.motion.Body)
    """
    particles: Particles
    box: Box
    dx: float
    h: float
    kernel: Kernel
    rho0: float
    u_ref: float
    terms: tuple = field(default_factory=tuple)
    name: str = "scene"
    bodies: tuple = field(default_factory=tuple)

    def __post_init__(self):
        check_range("dx", self.dx, 0.0, lo_open=True)
        check_range("h", self.h, 0.0, lo_open=True)
        check_range("rho0", self.rho0, 0.0, lo_open=True)
        check_range("u_ref", self.u_ref, 0.0, lo_open=True)
        for t in self.terms:
            if not isinstance(t, TERMS):
                raise ParameterError("terms", type(t).__name__, "instances of " + ", ".join(c.__name__ for c in TERMS))
        pa = self.particles
        if pa.dim != self.box.dim:
            raise ParameterError("particles.dim", pa.dim, f"the box dimension {self.box.dim}")
        if pa.n_fluid == 0:
            raise ParameterError("n_fluid", 0, ">= 1 fluid particle")
        if np.any(np.diff(pa.kind) < 0):
            raise ParameterError("particles.kind order", "unsorted", "fluid first, then walls (use Particles.from_arrays)")
        n_wall = pa.n - pa.n_fluid
        if n_wall and not self.has(Walls):
            raise ParameterError("terms", "wall particles without Walls()", "declare Walls() or remove the walls")
        if self.has(Walls) and not n_wall:
            raise ParameterError("terms", "Walls() without wall particles", "add wall particles or drop Walls()")
        if self.has(WallRepulsion) and not self.has(Walls):
            raise ParameterError("terms", "WallRepulsion() without Walls()", "declare Walls() with wall particles")
        seen = np.zeros(pa.n, bool)
        for body in self.bodies:
            if not isinstance(body, Body):
                raise ParameterError("bodies", type(body).__name__, "consph.sph.motion.Body instances")
            check_motion(body.motion, pa.dim)
            if body.rows.size == 0 or np.any(pa.kind[body.rows] != MOVING_WALL) or np.any(seen[body.rows]):
                raise ParameterError("bodies", "rows", "MOVING_WALL rows, each in at most one body")
            seen[body.rows] = True
        for a in range(pa.dim):
            if self.box.periodic[a]:
                continue
            lo, hi = self.box.lo[a], self.box.hi[a]
            bad = np.nonzero((pa.x[:, a] < lo) | (pa.x[:, a] > hi))[0]
            if bad.size:
                i = int(bad[0])
                raise ParameterError(f"x[{i}, {a}]", float(pa.x[i, a]), f"inside the domain [{lo}, {hi}]")
        nl = build(self.wrapped(pa.x), self.box, 1e-3 * self.dx, cell_size=min(self.dx, 0.5 * float(self.box.length.min())))
        if nl.nnz:
            i = int(np.nonzero(np.diff(nl.offsets))[0][0])
            raise ParameterError(f"x[{i}]", pa.x[i].tolist(),
                                 f"particles at least 1e-3 dx apart (particle {int(nl.indices[nl.offsets[i]])} overlaps)")

    def has(self, cls):
        return any(isinstance(t, cls) for t in self.terms)

    def term(self, cls):
        """The declared term of type ``cls``, or None."""
        return next((t for t in self.terms if isinstance(t, cls)), None)

    @property
    def dim(self):
        return self.box.dim

    @property
    def support(self):
        """Kernel support radius in metres."""
        return self.kernel.support * self.h

    def kernel_shape(self, r):
        """The kernel's dimensionless shape f(r / h) at the distance ``r`` (m) (W = sigma_d h^-d f)."""
        return float(w_q(self.kernel.kid, r / self.h, self.dim))

    def body_acceleration(self, time=None):
        """Sum of the declared body force and gravity, (dim,) array, or None; at ``time`` (s)
        gravity carries its ramp factor (Gravity.ramp), without it the full g."""
        acc = np.zeros(self.dim)
        found = False
        for t in self.terms:
            if isinstance(t, (BodyForce, Gravity)):
                acc += t.vector(self.dim, time)
                found = True
        return acc if found else None

    def pair_space(self):
        """The :data:`PairSpace` of the pair loops (kernel and domain)."""
        k, b = self.kernel, self.box
        return PairSpace(k.kid, self.h, k.support, b.lo, b.length, b.periodic, k.tag, images(b))

    def ramped(self):
        """True when gravity is ramped in (the integrators then update the body force every step)."""
        g = self.term(Gravity)
        return g is not None and g.ramp > 0.0

    def wrapped(self, x):
        """Positions with periodic axes wrapped into [lo, hi)."""
        x = x.copy()
        for a in np.nonzero(self.box.periodic)[0]:
            x[:, a] = self.box.lo[a] + np.mod(x[:, a] - self.box.lo[a], self.box.length[a])
        return x


class SceneBuilder:
    """Assemble a scene from blocks, wall boxes, polylines and raw arrays.

    Parameters
    ----------
    dim : int       1, 2 or 3
    dx : float      lattice spacing (m); every particle carries volume dx^dim
    rho0 : float    rest density (kg/m^3)
    """

    def __init__(self, dim, dx, rho0):
        self.dim = int(check_range("dim", dim, 1, 3))
        self.dx = float(check_range("dx", dx, 0.0, lo_open=True))
        self.rho0 = float(check_range("rho0", rho0, 0.0, lo_open=True))
        self._parts = []          # (x (n, dim), or a function of the wall layers giving it; kind; v; motion; volume)

    @staticmethod
    def wall_layers(kernel, h_factor):
        """Wall layers that fill the kernel support behind a wall: ceil(support h / dx) (Adami et al. 2012)."""
        return math.ceil(get_kernel(kernel).support * h_factor - 1e-9)

    def add_particles(self, x, kind=FLUID, v=None, motion=None):
        """Particles at positions ``x`` (n, dim) of one kind, with velocity v (m/s; None: at rest).

        Walls: ``kind=WALL`` with a tangential ``v`` is a sliding wall (a lid, a belt): its particles stay in
        place and the no-slip condition mirrors the fluid about their velocity (Adami et al. 2012, Eqs. 22-23);
        ``kind=MOVING_WALL`` particles advance with ``v`` every step (a body that moves); with a ``motion``
        (consph.sph.motion: Oscillation, Translation) they are one rigid body whose position and velocity
        follow it, r(t) = r(0) + s(t) (a piston).  The same ``kind``, ``v`` and ``motion`` apply to every
        ``add_*`` element below."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.dim)
        self._parts.append((x, kind, v, self._motion(kind, v, motion), None))
        return self

    def add_columns(self, lo, hi, surface, kind=FLUID):
        """Fluid columns dx wide over [lo, hi) across gravity (axis 1 up; in 3D columns over x and z) from
        y = lo[1] up to ``surface(x)`` (m, a function of the column's centre across, (k, dim-1) -> (k,)):
        each column holds the rows of the mean depth, evenly spaced up to its own surface, each particle the
        volume it fills (dx^(dim-1) times its row spacing), so that a surface off the lattice (a wave, a
        slope) starts at rest density.  The initial pressure: build(pressure="hydrostatic")."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        up = 1
        across = [a for a in range(self.dim) if a != up]
        base = lattice(lo[across], hi[across], self.dx)                   # column centres (k, dim-1)
        top = np.asarray(surface(base), dtype=np.float64).reshape(-1)
        if top.shape != (base.shape[0],) or not np.all(np.isfinite(top)) or np.any(top <= lo[up]):
            raise ParameterError("surface", "values", f"finite heights above {lo[up]} m, one per column")
        rows = max(int(round(float(np.mean(top - lo[up])) / self.dx)), 1)
        k = (np.arange(rows) + 0.5) / rows
        x = np.zeros((base.shape[0] * rows, self.dim))
        for j, a in enumerate(across):
            x[:, a] = np.repeat(base[:, j], rows)
        depth = np.repeat(top - lo[up], rows)
        x[:, up] = lo[up] + depth * np.tile(k, base.shape[0])
        volume = self.dx ** (self.dim - 1) * depth / rows
        self._parts.append((x, kind, None, None, volume))
        return self

    def _motion(self, kind, v, motion):
        if motion is None:
            return None
        if kind != MOVING_WALL or v is not None:
            raise ParameterError("motion", motion, "a MOVING_WALL element without its own v (the motion sets it)")
        return check_motion(motion, self.dim)

    def _add_walls(self, make, layers, kind, v, motion=None):
        """Wall particles ``make(layers)``; layers None: :meth:`wall_layers` of the kernel given to build()."""
        if layers is not None:
            check_integer("layers", layers, 1, None)
            return self.add_particles(make(layers), kind, v, motion)
        self._parts.append((make, kind, v, self._motion(kind, v, motion), None))
        return self

    def add_block(self, lo, hi, kind=FLUID, v=None, motion=None):
        """A lattice filling the box [lo, hi)."""
        return self.add_particles(lattice(lo, hi, self.dx), kind, v, motion)

    def add_wall_box(self, lo, hi, layers=None, kind=WALL, v=None, open_top=True):
        """Wall layers outside the box [lo, hi): below, beside, and (unless open_top) above; up is +y
        (axis 1; in 1D the only axis).  ``layers`` None: enough to fill the kernel support
        (:meth:`wall_layers`, at build())."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        up = min(1, self.dim - 1)

        def make(layers):
            t = layers * self.dx
            outer_lo, outer_hi = lo - t, hi + t
            if open_top:
                outer_hi[up] = hi[up]
            x = lattice(outer_lo, outer_hi, self.dx)
            return x[~np.all((x > lo) & (x < hi), axis=1)]
        return self._add_walls(make, layers, kind, v)

    def add_wall_polyline(self, points, layers=None, side=1.0, kind=WALL, v=None, motion=None):
        """2D wall layers along a polyline (see consph.sph.particles.polyline_layers); ``layers`` None:
        enough to fill the kernel support."""
        return self._add_walls(lambda n: polyline_layers(points, self.dx, n, side), layers, kind, v, motion)

    def build(self, box, periodic, terms, h_factor, kernel, u_ref, name="scene", pressure=None):
        """The Scene; ``box`` = (lo, hi), ``h_factor`` = h / dx, ``kernel`` a registry name.

        ``u_ref`` (m/s), the flow's reference speed, sets through the cases WCSPH's sound speed
        c0 = c0_factor u_ref (the API's WCSPHParams takes c0 itself) and, in the constrained scheme,
        the floor of the flow CFL limit (dt <= cfl h / max(max |v|, u_ref)) and the default speed of its
        artificial viscosity (10 u_ref, ConstrainedParams.av_speed).  ``pressure``: the initial
        pressure of the fluid, None (0), "hydrostatic" (:func:`hydrostatic_pressure` under the
        declared Gravity) or an array (n_fluid,) (Pa).
        """
        check_range("h_factor", h_factor, 0.5, 3.0)
        layers = self.wall_layers(kernel, h_factor)
        xs, kinds, vs = [np.zeros((0, self.dim))], [np.zeros(0, dtype=np.int8)], [np.zeros((0, self.dim))]
        vols = [np.zeros(0)]
        moving, start = [], 0
        for x, k, u, motion, volume in self._parts:
            x = x(layers) if callable(x) else x          # deferred walls: the layers of this kernel and h
            xs.append(x)
            kinds.append(np.full(len(x), k, dtype=np.int8))
            if motion is not None:
                u = motion.state(0.0)[1]
                moving.append((start, len(x), motion))
            vs.append(np.zeros_like(x) if u is None else np.broadcast_to(np.asarray(u, float), x.shape))
            vols.append(np.full(len(x), self.dx ** self.dim) if volume is None else volume)
            start += len(x)
        kind = np.concatenate(kinds)
        parts = Particles.from_arrays(np.concatenate(xs), kind, self.rho0, self.dx, np.concatenate(vs),
                                      np.concatenate(vols))
        row = np.empty(kind.size, np.int64)
        row[np.argsort(kind, kind="stable")] = np.arange(kind.size)   # from_arrays' order: input i -> row[i]
        bodies = tuple(Body(np.sort(row[i0:i0 + n]), motion) for i0, n, motion in moving)
        scene = Scene(parts, Box.make(box[0], box[1], periodic), self.dx, h_factor * self.dx,
                      get_kernel(kernel), self.rho0, float(u_ref), tuple(terms), name, bodies)
        nf = parts.n_fluid
        if isinstance(pressure, str) and pressure == "hydrostatic":
            parts.p[:nf] = hydrostatic_pressure(scene)
        elif pressure is not None:
            p = np.asarray(pressure, dtype=np.float64)
            if p.shape != (nf,) or not np.all(np.isfinite(p)):
                raise ParameterError("pressure", p.shape, f"None, 'hydrostatic' or finite values of shape ({nf},)")
            parts.p[:nf] = p
        return scene


def hydrostatic_pressure(scene):
    """rho0 |g| (h_s - h) of every fluid particle (n_fluid,) (Pa): h the height against the declared
    Gravity (one axis), h_s the free surface of its column (columns dx wide across gravity), half a
    spacing above the column's top particle (Adami et al. 2012, Sec. 4.1, still water); the spacing is
    dx on the lattice, a particle's volume over dx^(dim-1) in columns of their own spacing
    (SceneBuilder.add_columns)."""
    g = scene.term(Gravity)
    if g is None:
        raise ParameterError("pressure", "hydrostatic", "a scene that declares Gravity")
    gv = g.vector(scene.dim)
    axis = int(np.argmax(np.abs(gv)))
    if np.count_nonzero(gv) != 1:
        raise ParameterError("pressure", "hydrostatic", "gravity along one axis")
    pa = scene.particles
    x = pa.x[:pa.n_fluid]
    height = -np.sign(gv[axis]) * x[:, axis]
    across = [a for a in range(scene.dim) if a != axis]
    cols = np.floor(x[:, across] / scene.dx + 1e-6).astype(np.int64) if across else np.zeros((len(x), 0), np.int64)
    _, col = np.unique(cols, axis=0, return_inverse=True)
    col = col.ravel()
    top = np.full(col.max() + 1 if col.size else 0, -np.inf)
    np.maximum.at(top, col, height)
    m = pa.m[:pa.n_fluid]
    lattice_mass = scene.rho0 * scene.dx ** scene.dim
    spacing = np.where(m == lattice_mass, scene.dx, m / (scene.rho0 * scene.dx ** (scene.dim - 1)))
    return scene.rho0 * abs(gv[axis]) * (top[col] + 0.5 * spacing - height)
