"""3D from the same code as 2D: the channels and the still tank in 3D, the probes, the 3D dam break.

Tiny resolutions; the N = 20 figures of the issue are validation runs (validation/README.md, '3D').
"""
import json
import os
import types

import numpy as np
import pytest

from consph.analysis.probes import wall_pressure, water_height
from consph.cases import CASES
from consph.cases.dambreak3d import SIGNALS, Geometry, compare_signals, first_peak, load_experiment, time_lag
from consph.errors import ParameterError
from consph.run.simulate import run_case
from consph.schemes import get_scheme
from consph.sph.particles import FLUID


@pytest.mark.parametrize("case", ["poiseuille", "couette"])
@pytest.mark.parametrize("scheme", ["wcsph", "constrained"])
def test_three_d_channel_converges_to_the_analytic_series(case, scheme):
    """Periodic in x and z: v_x against the exact transient at t = 0.1 s falls with N (measured at N = 8 / 14:
    Poiseuille 3.2 / 1.5 %, Couette 1.8 / 1.0 %, both schemes), and the flow does not depend on z."""
    c = CASES[case]
    p = c.Params.from_overrides({"dim": 3})
    errs = []
    for n in (8, 14):
        sim = get_scheme(scheme).from_case(c.scene(p, n), p)
        while sim.t < 0.1 - 1e-12:
            sim.step(min(sim.stable_dt(), 0.1 - sim.t))
        errs.append(c.measure(sim, p)["L2_vx_rel_t0.1"])
        nf = sim.nf
        y, vx = sim.x[:nf, 1], sim.v[:nf, 0]
        rows = np.floor(y / sim.scene.dx).astype(int)      # the lattice rows at (i + 1/2) dx
        for r in np.unique(rows):                       # every row moves as one: translation invariance in x, z
            assert np.ptp(vx[rows == r]) <= 1e-9 * np.abs(vx).max()
        assert np.abs(sim.v[:nf, 1:]).max() < 1e-3 * np.abs(vx).max()
    assert errs[1] < 0.6 * errs[0] and errs[1] < 0.02


@pytest.mark.parametrize("scheme,bound", [("wcsph", 0.025), ("constrained", 0.15)])
def test_three_d_still_tank(tmp_path, scheme, bound):
    """A still 3D tank (N = 8, 0.45 m wide, T = 1 from the hydrostatic state) stays still and near
    rho0 g (H - y), row-averaged: the 2D test's regression bounds (measured 0.018 and 0.085)."""
    c = CASES["hydrostatic"]
    t = c.t_of_T(1.0)
    m = run_case("hydrostatic", scheme=scheme, resolution=8, t_end=t, out=str(tmp_path),
                 overrides={"ramp_T": 0, "dim": 3, "width": 0.45})
    e, tag = m["errors"], f"t{t:.6g}"
    assert m["dim"] == 3 and e[f"n_outside_tank_{tag}"] == 0
    assert e[f"p_err_rowavg_max_below3h_{tag}"] < bound
    assert e[f"Ek_over_Ep_{tag}"] < 1e-3


def test_three_d_tank_walls_close_every_side_but_the_top():
    c = CASES["hydrostatic"]
    s = c.scene(c.Params.from_overrides({"dim": 3, "width": 0.45}), 6)
    pa = s.particles
    w = pa.x[pa.kind != FLUID]
    f = pa.x[pa.kind == FLUID]
    for a in (0, 2):                                    # both end walls and both side walls
        assert w[:, a].min() < f[:, a].min() - s.dx and w[:, a].max() > f[:, a].max() + s.dx
    assert w[:, 1].min() < 0 and w[:, 1].max() < 1.0     # a floor, walls to 1 m, no roof


def _still_3d():
    """An unstepped 3D still tank at the hydrostatic pressure (a Scheme-like state)."""
    c = CASES["hydrostatic"]
    p = c.Params.from_overrides({"dim": 3, "width": 0.9, "ramp_T": 0})
    return get_scheme("wcsph").from_case(c.scene(p, 12), p), 0.9 / 12


def test_probes_read_the_hydrostatic_pressure_and_the_depth_in_3d():
    """Oracles: a wall sensor on the side wall z = 0 reads about rho0 g (H - y) (the 2D test's 6 % of
    rho0 g H), a height probe the depth H within dx/4, and a probe outside the water 0."""
    sim, dx = _still_3d()
    H = 0.9
    for y in (0.2, 0.5):
        pr, wet = wall_pressure(sim, (1.0, y, 0.0))
        assert abs(pr - 1000 * 9.81 * (H - y)) < 0.06 * 1000 * 9.81 * H
        assert 0.9 < wet < 1.1
    assert abs(water_height(sim, (1.0, 0.0, 0.45), 1.0) - H) <= 0.25 * dx + 1e-12
    assert wall_pressure(sim, (1.0, 1.2, 0.45)) == (0.0, 0.0)          # above the water and the walls


def test_dam_break_3d_geometry():
    """Particle counts of the column and the box, no fluid inside the box or the walls, sensors on the
    box's faces, and the probes at t = 0: dry sensors, H4 in the column reads its height, H1-H3 zero."""
    c = CASES["dam-break-3d"]
    p = c.Params().for_scheme("wcsph")
    n = 8
    s = c.scene(p, n)
    geo = Geometry(s.dx)
    pa, dx = s.particles, s.dx
    f = pa.x[pa.kind == FLUID]
    nx, nz = round((geo.length - geo.col_lo) / dx), round(geo.width / dx)
    assert len(f) == nx * n * nz
    w = pa.x[pa.kind != FLUID]
    inside_box = ((w[:, 0] > geo.box_x[0]) & (w[:, 0] < geo.box_x[1]) & (w[:, 1] > 0) & (w[:, 1] < geo.box_h)
                  & (w[:, 2] > geo.box_z[0]) & (w[:, 2] < geo.box_z[1]))
    assert np.count_nonzero(inside_box) == (round((geo.box_x[1] - geo.box_x[0]) / dx) * round(geo.box_h / dx)
                                            * round((geo.box_z[1] - geo.box_z[0]) / dx))
    # no fluid inside the box or beyond a wall face; the column stands on the floor against the end wall
    assert not np.any((f[:, 0] > geo.box_x[0]) & (f[:, 0] < geo.box_x[1]) & (f[:, 1] < geo.box_h))
    assert f[:, 1].min() == pytest.approx(0.5 * dx) and f[:, 0].max() == pytest.approx(geo.length - 0.5 * dx)
    assert f[:, 2].min() == pytest.approx(0.5 * dx) and f[:, 2].max() == pytest.approx(geo.width - 0.5 * dx)
    sensors = geo.sensors()
    assert list(sensors) == [f"P{i}" for i in range(1, 9)]
    for k in range(1, 5):
        assert sensors[f"P{k}"][0] == geo.box_x[1] and 0 < sensors[f"P{k}"][1] < geo.box_h
        assert sensors[f"P{k + 4}"][1] == geo.box_h and geo.box_x[0] < sensors[f"P{k + 4}"][0] < geo.box_x[1]
    sim = get_scheme("wcsph").from_case(s, p)
    row = c.record(sim, p)
    assert all(row[f"p_P{k}"] == 0.0 for k in range(1, 9))
    assert row["h_H1"] == row["h_H2"] == row["h_H3"] == 0.0
    assert abs(row["h_H4"] - geo.col_h) <= 0.25 * dx + 1e-12
    assert row["front_x"] == pytest.approx(geo.col_lo)


@pytest.mark.parametrize("n", [8, 10])        # 15 and 18 particle layers across: W/2 on a layer, between two
def test_dam_break_3d_snapshot_holds_one_whole_layer(n):
    """The snapshot's slab holds one whole layer of the column, and keeps it when the particles drift in z by
    less than dx/2; a slab bounded on two layers' planes (the tank's centre plane for an even count across)
    would keep a random part of each."""
    c = CASES["dam-break-3d"]
    p = c.Params().for_scheme("wcsph")
    s = c.scene(p, n)
    geo, dx, pa = Geometry(s.dx), s.dx, s.particles
    frozen = types.SimpleNamespace(scene=s, t=0.0, x=pa.x.copy(), kind=pa.kind, pressure=lambda: pa.p)
    one_layer = round((geo.length - geo.col_lo) / dx) * n
    assert np.count_nonzero(c.snapshot(frozen, p)["kind"] == FLUID) == one_layer
    frozen.x[:, 2] += np.random.default_rng(1).uniform(-0.45, 0.45, len(frozen.x)) * dx
    assert np.count_nonzero(c.snapshot(frozen, p)["kind"] == FLUID) == one_layer


@pytest.mark.parametrize("scheme,overrides", [("wcsph", {}), ("constrained", {}), ("constrained", {"formulation": "spook"})])
def test_dam_break_3d_runs_a_few_steps(tmp_path, scheme, overrides):
    m = run_case("dam-break-3d", scheme=scheme, resolution=5, t_end=0.03, out=str(tmp_path), overrides=overrides)
    assert m["status"] == "ok" and m["dim"] == 3
    with open(os.path.join(str(tmp_path), "timeseries.csv")) as fh:
        head = fh.readline().strip().split(",")
        last = [float(v) for v in fh.readlines()[-1].split(",")]
    assert all(s in head for s in SIGNALS) and np.all(np.isfinite(last))
    row = dict(zip(head, last))
    assert row["front_x"] < Geometry(0.55 / 5).col_lo           # the column has started to spread
    assert row["E_kin"] > 0.0
    saved = json.load(open(os.path.join(str(tmp_path), "metrics.json")))
    assert "h_H4_rms" in saved["errors"] and saved["errors"]["geometry_column_height_m"] == pytest.approx(0.55)
    # the boundary force's per-scheme default, resolved and recorded: Monaghan's D = 5 g h_col for WCSPH only
    assert saved["params"]["wall_repulsion"] == (5.0 if scheme == "wcsph" else 0.0)
    assert ("WallRepulsion" in saved["params"]["terms"]) == (scheme == "wcsph")


def test_dam_break_3d_wall_repulsion_default_depends_on_the_scheme():
    """None resolves per scheme, an explicit value is kept for either, and an unresolved None is refused by the
    scene, naming the parameter."""
    c = CASES["dam-break-3d"]
    p = c.Params()
    assert p.wall_repulsion is None
    assert p.for_scheme("wcsph").wall_repulsion == 5.0 and p.for_scheme("constrained").wall_repulsion == 0.0
    assert c.Params.from_overrides({"wall_repulsion": 2}).for_scheme("wcsph").wall_repulsion == 2.0
    assert c.Params.from_overrides({"wall_repulsion": 0}).for_scheme("wcsph").wall_repulsion == 0.0
    with pytest.raises(ParameterError, match="wall_repulsion"):
        c.scene(p, 5)
    with pytest.raises(ParameterError, match="wall_repulsion"):
        c.Params.from_overrides({"wall_repulsion": -1})


def test_experiment_data_and_the_signal_measures():
    """The package data: t increasing at about 1 kHz to 6.2 s, the heights in the order H1..H4 (arrival:
    H3 first, then H2, then H1 behind the box; H4 starts at the column height); compare_signals is 0 on
    the experiment itself and first_peak finds P1's first impact, not a later value."""
    t, exp = load_experiment()
    assert np.all(np.diff(t) > 5e-4) and t[-1] > 6.0
    arrival = {k: t[np.argmax(exp[k] > 0.05)] for k in ("h_H1", "h_H2", "h_H3")}
    assert arrival["h_H3"] < arrival["h_H2"] < arrival["h_H1"]
    assert abs(exp["h_H4"][0] - 0.55) < 0.01
    rows = [dict({"t": ti}, **{k: v[i] for k, v in exp.items()}) for i, ti in enumerate(t)]
    err = compare_signals(rows, t, exp, 0.55)
    assert all(err[f"{s}_rms"] == 0.0 for s in SIGNALS)
    assert all(err[f"{s}_peak_t"] == err[f"{s}_peak_t_exp"] for s in SIGNALS)
    tp, vp = first_peak(t, exp["p_P1"], 0.0, 1.5)
    assert 0.39 < tp < 0.45 and vp > 5000.0
    y = np.where(t < 1.0, 1.5 * np.exp(-((t - 0.4) / 0.02) ** 2), 2.0 * np.exp(-((t - 1.2) / 0.02) ** 2))
    assert first_peak(t, y, 0.0, 1.5)[0] == pytest.approx(0.4, abs=2e-3)    # the first, not the largest


def test_time_lag_recovers_a_known_shift():
    """Oracle: the experiment's own H4 and P1, delayed by 23 ms and sampled every 5 ms as a run's rows, give a
    lag of 23 ms and an RMS ratio well below 1; undelayed, a lag of 0 and a ratio of 1."""
    t, exp = load_experiment()
    rows_t = np.arange(0.0, 0.7, 0.005)
    for name, lo in (("h_H4", 0.0), ("p_P1", 0.35)):
        late = np.interp(rows_t - 0.023, t, exp[name])
        lag, ratio = time_lag(rows_t, late, t, exp[name], lo, 0.6)
        assert lag == pytest.approx(0.023, abs=1.5e-3) and ratio < 0.9, name
        lag0, ratio0 = time_lag(rows_t, np.interp(rows_t, t, exp[name]), t, exp[name], lo, 0.6)
        assert abs(lag0) <= 1.5e-3 and ratio0 == pytest.approx(1.0, abs=0.05), name
