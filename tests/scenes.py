"""Small scenes shared by the tests and benchmarks/bench_constrained.py (solver scenes, not cases).

Kept tiny (the suite runs from a cold numba cache) and free of pytest, so that a benchmark
can import this module with tests/ on sys.path.
"""
import numpy as np

from consph.analysis import analytic
from consph.sph import scene as sc

G, RHO0 = 9.81, 1000.0


def periodic_box(n=12, dim=2, L=1.0, terms=(), kernel="cubic_spline", h_factor=1.3, u_ref=1.0):
    """n^dim fluid particles filling a fully periodic box of side L (m)."""
    dx = L / n
    b = sc.SceneBuilder(dim=dim, dx=dx, rho0=1000.0)
    b.add_block([0.0] * dim, [L] * dim)
    return b.build(box=([0.0] * dim, [L] * dim), periodic=(True,) * dim, terms=list(terms),
                   h_factor=h_factor, kernel=kernel, u_ref=u_ref)


def still_column(n, H=1.0, layers=3):
    """An n x n water column of height H (m) filling a tank H wide (walls 1.5 H high, ``layers``
    layers of Adami walls), open top: Gravity, Walls and FreeSurface only, hydrostatic initial
    pressure rho0 g (H - y).  The solver scene of tests/schemes/test_constrained.py and
    benchmarks/bench_constrained.py (no viscosity, cubic spline, h = 1.3 dx)."""
    dx = H / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=RHO0)
    b.add_block([0, 0], [H, H])
    b.add_wall_box([0, 0], [H, 1.5 * H], layers=layers)
    s = b.build(box=([-layers * dx, -layers * dx], [H + layers * dx, 3 * H]), periodic=(False, False),
                terms=[sc.Gravity((0, -G)), sc.Walls(), sc.FreeSurface()], h_factor=1.3,
                kernel="cubic_spline", u_ref=np.sqrt(G * H))
    nf = s.particles.n_fluid
    s.particles.p[:nf] = analytic.hydrostatic_pressure(s.particles.x[:nf, 1], H, G, RHO0)
    return s


def two_bodies(n=12, layout="drop-pool", H=1.0, layers=3):
    """Two separate bodies of water in a tank H x 1.5 H (``layers`` layers of Adami walls, open top):
    ``layout`` "drop-pool": a square drop H/3 across, 0.2 H above a pool H/3 deep; "side-by-side": two
    square drops H/3 across, H/3 apart, H/4 above the floor.  n: particles across H.  Gravity, Walls
    and FreeSurface; at rest, no initial pressure (the drops fall freely).  The scene of the two-bodies
    crash (tests/schemes/test_two_bodies.py): the deepest particle by the bounding box sits beside the gap."""
    dx = H / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=RHO0)
    a = H / 3.0
    if layout == "drop-pool":
        b.add_block([0, 0], [H, a])
        b.add_block([H / 2 - a / 2, a + 0.2 * H], [H / 2 + a / 2, 2 * a + 0.2 * H])
    elif layout == "side-by-side":
        b.add_block([H / 6, H / 4], [H / 6 + a, H / 4 + a])
        b.add_block([H - H / 6 - a, H / 4], [H - H / 6, H / 4 + a])
    else:
        raise ValueError(layout)
    b.add_wall_box([0, 0], [H, 1.5 * H], layers=layers)
    return b.build(box=([-layers * dx, -layers * dx], [H + layers * dx, 3 * H]), periodic=(False, False),
                   terms=[sc.Gravity((0, -G)), sc.Walls(), sc.FreeSurface()], h_factor=1.3,
                   kernel="cubic_spline", u_ref=np.sqrt(G * H))
