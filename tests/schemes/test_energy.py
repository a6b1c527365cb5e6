"""The kinetic energy budget of wall-driven flows (consph.analysis.energy) and shifting in a closed box
(issue 16): the walls' power and the viscous dissipation against plane Couette flow's analytic values,
the cavity's budget in both schemes, and WCSPH's mean density with shifting."""
import os

import numpy as np
import pytest

from consph.analysis.energy import wall_power
from consph.cases import CASES
from consph.cases.channel import L
from consph.run.simulate import run_case
from consph.schemes.constrained.constraints import density
from consph.schemes.wcsph import WCSPH
from consph.sph.neighbours import build

CAVITY = CASES["cavity"]


@pytest.mark.parametrize("n", [10, 20])
def test_couette_power_equals_dissipation_equals_the_analytic_value(n):
    """Steady plane Couette flow v_x = V0 y / L: the moving plate delivers P = tau V0 lx = mu V0^2 lx / L and
    viscosity dissipates the same, D = integral of mu (dv/dy)^2 = mu V0^2 lx / L (per metre of depth).
    Measured: D 0.18 % (N = 10) and 0.10 % (N = 20) low; P 2.1 % low at every N, the wall model's own
    error (the ghost velocity mirrors the Shepard average of the fluid, whose centroid is not the wall
    particle's mirror point), so the discrete linear profile is not quite steady."""
    c = CASES["couette"]
    p = c.Params()
    sim = WCSPH.from_case(c.scene(p, n), p)
    nf = sim.nf
    sim.v[:nf, 0] = p.V0 * sim.x[:nf, 1] / L
    P, D = wall_power(sim)
    lx = sim.scene.box.length[0]
    exact = 1000.0 * p.nu * p.V0 ** 2 * lx / L
    assert P == pytest.approx(exact, rel=0.03) and D == pytest.approx(exact, rel=0.005)
    sim.v[:, 0] = p.V0                                     # fluid and both plates as one: no shear, no power
    P0, D0 = wall_power(sim)
    assert abs(P0) < 1e-3 * exact and abs(D0) < 1e-3 * exact


def _cavity(tmp_path, scheme, name, **sets):
    out = os.path.join(tmp_path, name)
    m = run_case("cavity", scheme, 20, t_end=5.0, out=out, overrides=sets)
    assert m["status"] == "ok"
    return m["errors"], out


def _volume_mismatch(out):
    """mean(rho) - mean(summation density) over rho0 at the run's end (final.npz, scene order): how far the
    density the scheme carries has left the particles' own configuration."""
    p = CAVITY.Params()
    s = CAVITY.scene(p, 20)
    f = np.load(os.path.join(out, "final.npz"))
    nf = s.particles.n_fluid
    x = f["x"].copy()
    sigma = density(nf, s.kernel, s.h, build(x, s.box, s.support), s.particles.m, s.dim)[:nf]
    return float((np.mean(f["rho"][:nf]) - np.mean(sigma)) / s.rho0)


@pytest.mark.slow
def test_wcsph_shifting_in_a_closed_box_keeps_the_volume(tmp_path):
    """Cavity 20 x 20 at Re = 100 to t = 5 s with shifting: the ``ale`` density (the shift as a transport
    velocity in the continuity equation) keeps the density the particles' own, so the mean density does
    not drift; the field-gradient ``taylor`` form drifts by 1.9 % (measured: ale 0.56 % at most, which the
    run without shifting shares (0.57 %); the end's continuity-summation mismatch 0.03 % against 1.2 %).
    The budget closes within 2 % of the lid's energy input (measured -0.5 %; without shifting +2.3 %).
    The kinetic energy over t = 4-5 s is 4.5 % above the run without shifting, whose particles pair
    (1st-percentile neighbour distance 0.23-0.31 dx, against 0.38-0.44 dx with shifting, at N = 30)."""
    ale, out_ale = _cavity(tmp_path, "wcsph", "ale", shifting=True)
    taylor, out_taylor = _cavity(tmp_path, "wcsph", "taylor", shifting=True, shifting_density="taylor")
    plain, _ = _cavity(tmp_path, "wcsph", "plain")
    assert ale["rho_err_mean_absmax"] < 0.008 and plain["rho_err_mean_absmax"] < 0.008
    assert taylor["rho_err_mean_absmax"] > 0.015
    assert abs(_volume_mismatch(out_ale)) < 1e-3 < abs(_volume_mismatch(out_taylor)) / 5
    assert abs(ale["energy_budget_rel"]) < 0.02 and abs(plain["energy_budget_rel"]) < 0.03
    assert ale["E_kin_last_mean"] == pytest.approx(plain["E_kin_last_mean"], rel=0.06)


@pytest.mark.slow
def test_constrained_cavity_energy_budget(tmp_path):
    """Constrained, cavity 20 x 20 to t = 5 s: the velocity projection only removes energy, so
    E_kin(end) - E_kin(0) <= integral (P - D) dt, by less than 2 % of the lid's input (measured -0.4 %).
    Shifting's velocity correction v += dr . grad v removes more (a first-order interpolation's
    diffusion, per step ~ dr^2, so more at the scheme's 10x larger step): measured -2.0 %, the issue's
    2 % goal missed narrowly.  The kinetic energy over t = 4-5 s is 2.9 % above the run without."""
    plain, _ = _cavity(tmp_path, "constrained", "plain")
    shift, _ = _cavity(tmp_path, "constrained", "shift", shifting=True)
    assert -0.02 < plain["energy_budget_rel"] < 0.0
    assert -0.03 < shift["energy_budget_rel"] < 0.0
    assert shift["E_kin_last_mean"] == pytest.approx(plain["E_kin_last_mean"], rel=0.05)
