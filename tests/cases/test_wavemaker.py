"""The piston wavemaker (consph.cases.wavemaker): linear theory, the wave measures, the geometry, short runs."""
import csv
import json
import math
import os

import numpy as np
import pytest

from consph.cases import CASES
from consph.cases.wavemaker import (G, group_velocity, harmonic_height, piston_height_ratio, wave_measures,
                                    wavenumber)
from consph.errors import ParameterError
from consph.run.simulate import run_case
from consph.sph.particles import FLUID, MOVING_WALL

WM = CASES["wavemaker"]


def test_linear_theory_limits():
    """The dispersion relation holds; H / S tends to k h in shallow water (Galvin's law) and to 2 in deep
    water (Dean & Dalrymple 1991, Ch. 6); c_g tends to sqrt(g h) and to half the phase speed."""
    for T, h in ((1.2, 0.5), (5.0, 0.1), (0.5, 2.0)):
        w = 2 * math.pi / T
        k = wavenumber(w, h)
        assert G * k * math.tanh(k * h) == pytest.approx(w * w, rel=1e-12)
    assert piston_height_ratio(1e-3) == pytest.approx(1e-3, rel=1e-3)
    assert piston_height_ratio(20.0) == pytest.approx(2.0, rel=1e-9)
    w = 2 * math.pi / 50.0
    k = wavenumber(w, 0.1)
    assert group_velocity(w, k, 0.1) == pytest.approx(math.sqrt(G * 0.1), rel=1e-3)
    w = 2 * math.pi / 0.5
    k = wavenumber(w, 10.0)
    assert group_velocity(w, k, 10.0) == pytest.approx(0.5 * w / k, rel=1e-9)


def test_wave_measures_on_a_sine():
    """A sine of height 0.05 m and period 1.2 s sampled at 50 Hz: the height within 1 % (the samples miss
    the crests by up to a fiftieth of a period), the period within 0.1 %; an empty window gives None."""
    t = np.arange(0.0, 10.0, 0.02)
    eta = 0.025 * np.sin(2 * np.pi * t / 1.2 + 0.3) + 0.004
    H, T = wave_measures(t, eta, 1.2, 2.0, 9.0)
    assert H == pytest.approx(0.05, rel=0.01) and T == pytest.approx(1.2, rel=1e-3)
    # a second harmonic beating with it changes the crest-to-trough height, not the first harmonic's
    eta2 = eta + 0.004 * np.cos(2 * np.pi * t / 0.55)
    assert harmonic_height(t, eta2, 1.2, 2.0, 9.2) == pytest.approx(0.05, rel=2e-3)
    assert harmonic_height(t, eta, 1.2, 2.0, 2.5) is None
    assert wave_measures(t, eta, 1.2, 2.0, 2.5) == (None, None)


def test_geometry_and_parameters():
    p = WM.Params()
    s = WM.scene(p, 5)
    pa, dx = s.particles, s.dx
    assert dx == pytest.approx(0.1)
    f = pa.x[pa.kind == FLUID]
    assert len(f) == 50 * 5 and f[:, 0].min() == pytest.approx(0.5 * dx) and f[:, 1].max() < p.depth
    body = s.bodies[0]
    assert np.all(pa.kind[body.rows] == MOVING_WALL) and np.all(pa.x[body.rows, 0] < 0.0)
    assert body.motion.state(p.period / 2)[0][0] == pytest.approx(p.stroke)        # full stroke at T / 2
    assert np.all(pa.p[pa.kind == FLUID] > 0.0)                                     # hydrostatic start
    with pytest.raises(ParameterError, match="stroke"):
        WM.Params(stroke=0.0)
    with pytest.raises(ParameterError, match="x_P1"):
        WM.Params(x_P1=-1.0)


@pytest.mark.parametrize("scheme", ["wcsph", "constrained"])
def test_short_run(tmp_path, scheme):
    """Two periods at N = 5: the piston's row follows its motion, the water rises at the piston as it pushes
    and the first probe sees a wave; the measures are absent (the window opens at 3.9 s), the theory's present."""
    out = str(tmp_path)
    p = WM.Params()
    m = run_case("wavemaker", scheme, 5, t_end=2 * p.period, out=out)
    assert m["status"] == "ok"
    rows = list(csv.DictReader(open(os.path.join(out, "timeseries.csv"))))
    assert list(rows[0]) == ["t", "s_piston", "eta_P1", "eta_P2", "E_kin"]
    s = np.array([float(r["s_piston"]) for r in rows])
    t = np.array([float(r["t"]) for r in rows])
    assert np.allclose(s, 0.5 * p.stroke * (1 - np.cos(2 * np.pi * t / p.period)), atol=1e-15)
    eta = np.array([float(r["eta_P1"]) for r in rows])
    assert abs(eta[0]) < 0.26 * 0.1 and np.ptp(eta) > 0.2 * p.stroke
    e = m["errors"]
    assert e["H_P1"] is None and e["H_P1_err"] is None
    assert e["H_theory"] == pytest.approx(piston_height_ratio(e["kh"]) * p.stroke)
    assert os.path.exists(os.path.join(out, "probes.png"))
    assert json.load(open(os.path.join(out, "metrics.json")))["headline_error"] == "H_P1_err"
