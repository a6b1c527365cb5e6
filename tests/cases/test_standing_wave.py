"""The standing wave (consph.cases.standingwave) and the builder's columns (SceneBuilder.add_columns)."""
import csv
import math
import os

import numpy as np
import pytest

from consph.cases import CASES
from consph.cases.standingwave import extrema, mode_measures
from consph.errors import ParameterError
from consph.run.simulate import run_case
from consph.sph import scene as sc
from consph.sph.particles import FLUID

SW = CASES["standing-wave"]


def test_columns_fill_their_surface_at_rest_density():
    """Columns to eta = H + a cos(kx): each holds N rows evenly spaced up to its surface, each particle the
    volume it fills, so the mass is rho0 times the water's area (the cosine's cell-centre sum is 0), the
    pressure hydrostatic under each column's own surface (exact), and a non-positive surface is refused."""
    H, a, L, n = 0.5, 0.02, 1.0, 10
    dx = H / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_columns([0.0, 0.0], [L, H], lambda c: H + a * np.cos(math.pi * c[:, 0] / L))
    b.add_wall_box([0.0, 0.0], [L, 2 * H], layers=3)
    s = b.build(box=([-0.2, -0.2], [L + 0.2, 2 * H]), periodic=(False, False),
                terms=[sc.Gravity((0.0, -9.81)), sc.Walls(), sc.FreeSurface()], h_factor=1.3,
                kernel="cubic_spline", u_ref=1.0, pressure="hydrostatic")
    pa = s.particles
    f = pa.kind == FLUID
    x, m = pa.x[f], pa.m[f]
    assert f.sum() == (L / dx) * n and m.sum() == pytest.approx(1000.0 * H * L, rel=1e-12)
    eta = H + a * np.cos(math.pi * x[:, 0] / L)
    assert np.allclose(pa.p[f], 1000.0 * 9.81 * (eta - x[:, 1]), rtol=1e-12, atol=1e-9)
    top = np.array([x[np.isclose(x[:, 0], c), 1].max() for c in np.unique(x[:, 0])])
    spacing = m[np.argsort(x[:, 0], kind="stable")][::n] / (1000.0 * dx)
    assert np.allclose(top + 0.5 * spacing, H + a * np.cos(math.pi * np.unique(x[:, 0]) / L))
    with pytest.raises(ParameterError, match="surface"):
        sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0).add_columns([0.0, 0.0], [L, H], lambda c: 0.0 * c[:, 0])


def test_mode_measures_on_a_damped_cosine():
    """Oracle: a damped oscillator released from rest, a e^(-g t) (cos w t + (g / w) sin w t), whose extrema
    lie at t = n T / 2 with the values +-a e^(-g n T / 2), sampled at T / 40 and with noise of 1e-3 a:
    period within 0.1 %, rate within 1 %; the noise adds no extrema."""
    T, g = 1.18, 0.3
    w = 2 * np.pi / T
    t = np.arange(0.0, 5.0 * T, T / 40)
    a = 0.01 * np.exp(-g * t) * (np.cos(w * t) + g / w * np.sin(w * t))
    a += 1e-5 * np.random.default_rng(3).standard_normal(t.size)
    te, ve = extrema(t, a)
    assert te.size >= 8 and np.all(np.diff(np.sign(ve)) != 0)
    period, rate = mode_measures(t, a, 4 * T)
    assert period == pytest.approx(T, rel=1e-3) and rate == pytest.approx(g, rel=1e-2)
    assert mode_measures(t[:30], a[:30]) == (None, None)


@pytest.mark.parametrize("scheme,periodic", [("wcsph", False), ("wcsph", True), ("constrained", False)])
def test_short_run(tmp_path, scheme, periodic):
    """Three quarters of a period at N = 5: the probes read the initial mode (A1(0) within 8 % of a), the
    surface swings through zero to the other side, and the energy is exchanged (E_kin > 0)."""
    out = str(tmp_path)
    m = run_case("standing-wave", scheme, 5, out=out, overrides={"periods": 0.75, "periodic": periodic})
    assert m["status"] == "ok"
    rows = list(csv.DictReader(open(os.path.join(out, "timeseries.csv"))))
    assert list(rows[0]) == ["t", "A1", "E_kin", "E_pot"]
    a1 = np.array([float(r["A1"]) for r in rows])
    assert a1[0] == pytest.approx(0.01, rel=0.08)          # measured 0.0095 at N = 5 (0.00995 at N = 10)
    assert a1.min() < -0.3 * 0.01 and float(rows[-1]["E_kin"]) > 0.0
    e = m["errors"]
    assert e["period_linear"] == pytest.approx(SW.theory(SW.Params())["period"])
    assert e["period"] is None                              # fewer than three extrema in 0.75 T
    assert os.path.exists(os.path.join(out, "mode.png"))


def test_length_must_fit_the_lattice():
    with pytest.raises(ParameterError, match="length"):
        SW.scene(SW.Params(length=1.03), 10)
