"""The lid-driven cavity (consph.cases.cavity): geometry, the Shepard interpolation, short runs of both schemes."""
import csv
import json
import os

import numpy as np
import pytest

from consph.cases import CASES
from consph.cases.cavity import GHIA_U, GHIA_V, U, shepard_velocity
from consph.cases.references import load_reference
from consph.errors import ParameterError
from consph.run.simulate import run_case
from consph.schemes.wcsph import WCSPH
from consph.sph.kernels import get_kernel
from consph.sph.particles import FLUID, MOVING_WALL, WALL, lattice
from consph.sph.scene import SceneBuilder, Viscosity, Walls

CAVITY = CASES["cavity"]


def _lid(x, kind):
    return (kind != FLUID) & (x[:, 1] > 1.0)


@pytest.mark.parametrize("n,kernel,h_factor", [(10, "cubic_spline", 1.3), (12, "wendland_c2", 2.0)])
def test_geometry(n, kernel, h_factor):
    p = CAVITY.Params(kernel=kernel, h_factor=h_factor)
    s = CAVITY.scene(p, n)
    pa, dx = s.particles, 1.0 / n
    k = SceneBuilder.wall_layers(kernel, h_factor)
    assert np.isclose(s.dx, dx) and np.isclose(s.u_ref, U)
    assert pa.n_fluid == n * n
    lid = _lid(pa.x, pa.kind)
    walls = (pa.kind != FLUID) & ~lid
    # left, right and bottom: (n + 2k) x (n + k) minus the fluid's n x n; the lid: (n + 2k) x k over the full width
    assert np.count_nonzero(walls) == (n + 2 * k) * (n + k) - n * n
    assert np.count_nonzero(lid) == (n + 2 * k) * k
    assert not np.any(pa.kind == MOVING_WALL)                      # a sliding lid is a fixed WALL
    assert np.all(pa.kind[pa.n_fluid:] == WALL)
    xf = pa.x[:pa.n_fluid]
    assert xf.min() > 0.0 and xf.max() < 1.0                       # no fluid particle inside a wall
    assert np.isclose(xf.min(), 0.5 * dx) and np.isclose(xf.max(), 1.0 - 0.5 * dx)
    xw = pa.x[pa.n_fluid:]
    assert not np.any(np.all((xw > 0.0) & (xw < 1.0), axis=1))     # no wall particle inside the cavity
    assert np.allclose(pa.v[lid], [U, 0.0]) and np.allclose(pa.v[~lid], 0.0)
    assert np.isclose(pa.x[lid, 0].min(), -(k - 0.5) * dx) and np.isclose(pa.x[lid, 0].max(), 1.0 + (k - 0.5) * dx)
    assert np.isclose(pa.x[walls, 1].max(), 1.0 - 0.5 * dx)        # side walls end at y = 1: the corners are the lid's
    assert np.allclose(s.box.lo, -k * dx) and np.allclose(s.box.hi, 1.0 + k * dx)
    assert {type(t).__name__ for t in s.terms} == {"Viscosity", "Walls"}
    assert np.isclose(s.terms[0].nu, 0.01) and s.terms[0].form == "morris"


def test_params():
    assert CAVITY.Params().nu == pytest.approx(0.01)
    assert CAVITY.Params(Re=400).nu == pytest.approx(1.0 / 400)
    assert CAVITY.Params.from_overrides({"Re": "250"}).nu == pytest.approx(1.0 / 250)
    for bad in ({"Re": 0.5}, {"Re": 2e4}, {"nu": 0.02}, {"output_dt": 0.0}):
        with pytest.raises(ParameterError):
            CAVITY.Params(**bad)
    with pytest.raises(ParameterError):
        CAVITY.scene(CAVITY.Params(), 3)
    names = {f[0] for f in (load_reference(GHIA_U), load_reference(GHIA_V))}
    assert names == {GHIA_U, GHIA_V}
    for name in (GHIA_U, GHIA_V):
        _, src, c, val = load_reference(name)
        assert "Ghia" in src and len(c) == 17 and c[0] == 0.0 and c[-1] == 1.0 and np.all(np.diff(c) > 0)
    assert load_reference(GHIA_U)[3][-1] == 1.0 and load_reference(GHIA_V)[3][-1] == 0.0


def _lattice_state(dx):
    x = lattice([0.0, 0.0], [1.0, 1.0], dx)
    m = np.full(len(x), 1000.0 * dx * dx)
    rho = 1000.0 * (1.0 + 0.01 * np.sin(7.0 * x[:, 0]))               # V_b = m_b / rho_b need not be dx^2
    return x, m, rho


def test_shepard_constant_field_is_exact():
    dx = 0.1
    x, m, rho = _lattice_state(dx)
    k = get_kernel("cubic_spline")
    rng = np.random.default_rng(5)
    pts = np.vstack([rng.uniform(0.0, 1.0, (50, 2)), [[0.5, 0.0], [0.5, 1.0], [0.0, 0.5], [0.0, 0.0]]])
    v = np.broadcast_to([0.3, -0.7], x.shape).copy()
    # wall rows after the fluid: a different velocity that must not enter the fluid-only sum
    xw = np.array([[0.5, -0.05], [0.5, 1.05]])
    out = shepard_velocity(np.vstack([x, xw]), np.vstack([v, [[50.0, 50.0], [50.0, 50.0]]]), np.append(m, [1, 1]),
                           np.append(rho, [1, 1]), len(x), pts, k, 1.3 * dx)
    assert np.allclose(out, [0.3, -0.7], rtol=0, atol=1e-13)
    far = shepard_velocity(x, v, m, rho, len(x), [[5.0, 5.0]], k, 1.3 * dx)
    assert np.all(np.isnan(far))                                         # no fluid within the support


@pytest.mark.parametrize("n", [10, 20])
def test_shepard_linear_field(n):
    """Exact at the lattice's symmetry points; elsewhere inside the off-set of the weights' centroid,
    |delta| <= 0.0035 dx on a full lattice (first order, small constant); near a wall the cut support
    shifts the centroid into the fluid (about 0.33 dx at half a spacing from the face)."""
    dx = 1.0 / n
    x = lattice([0.0, 0.0], [1.0, 1.0], dx)
    m, rho = np.full(len(x), 1000.0 * dx * dx), np.full(len(x), 1000.0)
    k, h = get_kernel("cubic_spline"), 1.3 * dx
    B = np.array([[3.0, -1.0], [0.5, 2.0]])

    def field(r):
        return np.array([2.0, -1.0]) + r @ B.T

    c = 0.5 - 0.5 * dx
    sym = np.array([[c, c], [0.5, 0.5], [c, 0.5], [0.5, c]])            # a site, a cell corner, edge midpoints
    out = shepard_velocity(x, field(x), m, rho, len(x), sym, k, h)
    assert np.allclose(out, field(sym), rtol=0, atol=1e-12)
    rng = np.random.default_rng(n)
    pts = rng.uniform(0.3, 0.7, (100, 2))
    err = shepard_velocity(x, field(x), m, rho, len(x), pts, k, h) - field(pts)
    delta = np.linalg.solve(B, err.T).T                                   # the centroid's offset
    assert np.abs(delta).max() <= 0.0036 * dx
    face = np.array([[0.5, 0.5 * dx]])                                    # half a spacing above the floor
    d = shepard_velocity(x, x, m, rho, len(x), face, k, h) - face
    assert 0.3 * dx < d[0, 1] < 0.36 * dx and abs(d[0, 0]) < 1e-12


def test_measures_on_the_unstepped_scene():
    """At rest: every interior Ghia point's error is the tabulated value itself; boundary points excluded."""
    p = CAVITY.Params()
    sim = WCSPH.from_case(CAVITY.scene(p, 10), p)
    e = CAVITY.measure(sim, p)
    for name, key in ((GHIA_U, "u"), (GHIA_V, "v")):
        _, _, c, val = load_reference(name)
        inner = val[(c > 0) & (c < 1)]
        assert e[f"{key}_centre_rms_ghia"] == pytest.approx(np.sqrt(np.mean(inner ** 2)))
        assert e[f"{key}_centre_max_ghia"] == pytest.approx(np.abs(inner).max())
    _, _, yg, _ = load_reference(GHIA_U)
    u, v = CAVITY.centrelines(sim, yg, yg)
    assert u[0] == 0.0 and u[-1] == U and v[0] == 0.0 and v[-1] == 0.0
    p200 = CAVITY.Params(Re=200)
    assert CAVITY.measure(sim, p200) == {}                                # no tables at Re = 200
    row = CAVITY.record(sim, p)
    assert list(row) == ["t", "E_kin", "rho_err_mean", "rho_err_max", "P_lid", "D_visc"] and row["E_kin"] == 0.0
    assert row["P_lid"] > 0.0 and row["D_visc"] == row["P_lid"]           # fluid at rest: all the lid gives is lost


def _check_run(out, m, scheme):
    d = np.load(os.path.join(out, "final.npz"))
    scene = CAVITY.scene(CAVITY.Params(), 10)
    x0, kind = scene.particles.x, scene.particles.kind
    assert np.array_equal(d["kind"], kind)
    f = kind == FLUID
    lid = _lid(x0, kind)
    assert np.array_equal(d["x"][~f], x0[~f])                             # walls and lid did not move
    assert np.allclose(d["v"][lid], [U, 0.0]) and np.allclose(d["v"][~f & ~lid], 0.0)
    xf = d["x"][f]
    assert xf.min() > 0.0 and xf.max() < 1.0                              # inside the box
    rows = list(csv.DictReader(open(os.path.join(out, "timeseries.csv"))))
    assert list(rows[0]) == ["t", "E_kin", "rho_err_mean", "rho_err_max", "P_lid", "D_visc"]
    E = np.array([float(r["E_kin"]) for r in rows])
    assert E[0] == 0.0 and np.all(E[1:] > 0.0) and E[-1] > E[1]             # the lid drives the fluid
    assert max(float(r["rho_err_max"]) for r in rows) < (0.05 if scheme == "wcsph" else 2e-3)
    for k in ("u_centre_rms_ghia", "u_centre_max_ghia", "v_centre_rms_ghia", "v_centre_max_ghia", "E_kin_rate_rel"):
        assert np.isfinite(m["errors"][k]), k
    assert m["headline_error"] == "u_centre_rms_ghia"
    for name, key in ((GHIA_U, "u"), (GHIA_V, "v")):                       # closer to Ghia than the fluid at rest
        _, _, c, val = load_reference(name)
        assert m["errors"][f"{key}_centre_rms_ghia"] < 0.9 * np.sqrt(np.mean(val[(c > 0) & (c < 1)] ** 2)), key
    assert os.path.exists(os.path.join(out, "centrelines.png")) and os.path.exists(os.path.join(out, "speed.png"))
    assert json.load(open(os.path.join(out, "metrics.json")))["status"] == "ok"


@pytest.mark.parametrize("scheme,t_end", [("wcsph", 0.3), ("constrained", 0.5)])
def test_short_run(tmp_path, scheme, t_end):
    out = str(tmp_path)
    m = run_case("cavity", scheme=scheme, resolution=10, t_end=t_end, out=out, overrides={"output_dt": 0.02})
    assert m["n_steps"] > 10
    _check_run(out, m, scheme)


def test_other_reynolds_number_runs_without_ghia_errors(tmp_path):
    out = str(tmp_path)
    m = run_case("cavity", scheme="constrained", resolution=8, t_end=0.2, out=out, overrides={"Re": 400})
    assert not any(k.endswith("_ghia") for k in m["errors"]) and "E_kin_rate_rel" in m["errors"]
    assert m["params"]["nu"] == pytest.approx(1.0 / 400)
    assert os.path.exists(os.path.join(out, "centrelines.png"))


def test_a_moving_wall_lid_would_leave(tmp_path):
    """Why the lid is a fixed WALL: as MOVING_WALL particles it advances with its velocity."""
    from consph.errors import RunFailed
    b = SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0.0, 0.0], [1.0, 1.0])
    b.add_wall_box([0.0, 0.0], [1.0, 1.0], layers=3)
    b.add_block([-0.3, 1.0], [1.3, 1.3], kind=MOVING_WALL, v=(1.0, 0.0))
    s = b.build(box=([-0.3, -0.3], [1.3, 1.3]), periodic=(False, False), terms=[Viscosity(0.01, "morris"), Walls()],
                h_factor=1.3, kernel="cubic_spline", u_ref=1.0)
    p = CAVITY.Params()
    sim = WCSPH.from_case(s, p)
    with pytest.raises(RunFailed, match="escaped"):
        while sim.t < 0.2:
            sim.step(sim.stable_dt())
