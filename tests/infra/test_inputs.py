"""Bad input is a clear error naming the parameter; a blow-up stops with a diagnostic."""
import json
import os

import numpy as np
import pytest

from scenes import periodic_box
from consph.sph import scene as sc
from consph.run.cli import main
from consph.errors import ParameterError, RunFailed
from consph.run.simulate import run_case
from consph.schemes.wcsph import WCSPH, WCSPHParams


def _builder():
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0, 0], [1, 1])
    return b


def _build(b, **kw):
    args = dict(box=([0, 0], [1, 1]), periodic=(True, True), terms=[], h_factor=1.3,
                kernel="cubic_spline", u_ref=1.0)
    args.update(kw)
    return b.build(**args)


def test_overlapping_particles():
    b = _builder()
    b.add_particles([[0.05, 0.05]])
    with pytest.raises(ParameterError, match="overlaps"):
        _build(b)


def test_out_of_domain_particle():
    b = _builder()
    b.add_particles([[0.5, 1.5]])
    with pytest.raises(ParameterError, match=r"x\[\d+, 1\]"):
        _build(b, periodic=(True, False))


@pytest.mark.parametrize("kw,name", [(dict(h_factor=0.0), "h_factor"), (dict(h_factor=-1.0), "h_factor"),
                                     (dict(kernel="gauss"), "kernel"), (dict(u_ref=0.0), "u_ref")])
def test_bad_scene_parameters(kw, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        _build(_builder(), **kw)


@pytest.mark.parametrize("make,name", [(lambda: sc.SceneBuilder(2, 0.0, 1000.0), "dx"),
                                       (lambda: sc.SceneBuilder(2, -0.1, 1000.0), "dx"),
                                       (lambda: sc.SceneBuilder(2, 0.1, 0.0), "rho0"),
                                       (lambda: sc.Viscosity(-1e-6), "nu"),
                                       (lambda: sc.Viscosity(1e-6, "laplace"), "viscosity"),
                                       (lambda: WCSPHParams(c0=0.0), "c0"),
                                       (lambda: WCSPHParams(c0=-1.0), "c0"),
                                       (lambda: WCSPHParams(c0=1.0, cfl=2.0), "cfl")])
def test_bad_physical_parameters(make, name):
    with pytest.raises(ParameterError, match=f"'{name}'") as exc:
        make()
    assert "allowed" in str(exc.value)


def test_error_message_names_value_and_range():
    with pytest.raises(ParameterError) as exc:
        sc.Viscosity(-2.5)
    assert str(exc.value) == "parameter 'nu' = -2.5 is invalid: allowed >= 0.0"


def test_forced_dt_above_stability_limit():
    s = periodic_box(n=10, terms=[sc.Viscosity(1e-3)])
    with pytest.raises(ParameterError, match="'dt'.*stability limit"):
        WCSPH(s, WCSPHParams(c0=10.0, dt=1.0))


def test_unknown_case_kernel_and_set_key(tmp_path):
    with pytest.raises(ParameterError, match="'case'"):
        run_case("lid-driven", out=str(tmp_path))
    with pytest.raises(ParameterError, match="'kernel'"):
        run_case("poiseuille", resolution=10, t_end=0.01, out=str(tmp_path), overrides={"kernel": "gauss"})
    with pytest.raises(ParameterError, match="--set colour"):
        run_case("poiseuille", resolution=10, t_end=0.01, out=str(tmp_path), overrides={"colour": 1})
    with pytest.raises(ParameterError, match="'nu'"):
        run_case("poiseuille", resolution=10, t_end=0.01, out=str(tmp_path), overrides={"nu": -1})


def test_cli_exit_status_2_for_bad_input(capsys):
    assert main(["run", "poiseuille", "--set", "h_factor=-1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "h_factor" in err and "-1" in err and err.count("\n") == 1


def _step_until_failure(sim, n=50):
    for _ in range(n):
        sim.step(sim.stable_dt())


def test_nan_is_caught_with_step_time_and_particle():
    s = periodic_box(n=10, terms=[sc.Viscosity(1e-3)])
    sim = WCSPH(s, WCSPHParams(c0=10.0))
    sim.v[7, 0] = np.nan
    with pytest.raises(RunFailed) as exc:
        sim.step(1e-3)
    d = exc.value.diagnostic
    assert d["check"] == "nan" and d["step"] == 1 and d["t"] > 0
    assert not np.all(np.isfinite(sim.v[d["particle"]]))    # NaN spreads to neighbours within a step
    assert d["remedy"]


def test_escaping_particle_is_caught():
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0, 0], [1, 1])
    s = b.build(box=([0, 0], [1, 1.2]), periodic=(True, False), terms=[], h_factor=1.3,
                kernel="cubic_spline", u_ref=1.0)
    sim = WCSPH(s, WCSPHParams(c0=10.0, rho_err_bound=0.99))
    top = int(np.argmax(sim.x[:, 1]))
    sim.v[top, 1] = 50.0
    with pytest.raises(RunFailed) as exc:
        _step_until_failure(sim)
    assert exc.value.diagnostic["check"] == "escaped" and exc.value.diagnostic["particle"] == top


def test_density_bound_stops_run_and_keeps_outputs(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(RunFailed) as exc:
        run_case("poiseuille", resolution=10, t_end=0.5, out=out,
                 overrides={"rho_err_bound": 1e-12, "vtk_every": 1})
    assert exc.value.diagnostic["check"] == "density"
    m = json.load(open(os.path.join(out, "metrics.json")))
    assert m["status"] == "failed" and m["failure"]["check"] == "density" and m["failure"]["step"] >= 1
    assert os.path.exists(os.path.join(out, "vtk", "particles.pvd"))
    assert os.path.exists(os.path.join(out, "failed_state.npz"))


def test_cli_exit_status_1_for_failed_run(tmp_path, capsys):
    rc = main(["run", "couette", "--resolution", "10", "--t-end", "0.5", "--out", str(tmp_path),
               "--set", "rho_err_bound=1e-12", "--quiet"])
    assert rc == 1
    assert "density" in capsys.readouterr().err


@pytest.mark.parametrize("scheme", ["wcsph", "constrained"])
@pytest.mark.parametrize("dt", [-1e-3, 0.0, float("nan"), float("inf")])
def test_step_refuses_a_bad_dt(scheme, dt):
    """issue 31, item 11: step(-1e-3) and step(nan) were accepted."""
    from consph.cases import get_case
    from consph.schemes import get_scheme
    c = get_case("dam-break")
    p = c.Params().for_scheme(scheme)
    sim = get_scheme(scheme).from_case(c.scene(p, 8), p)
    with pytest.raises(ParameterError, match="'dt'"):
        sim.step(dt)
    assert sim.n_steps == 0


def test_gravity_refuses_a_non_finite_component():
    with pytest.raises(ParameterError, match=r"Gravity.g\[1\]"):
        sc.Gravity((0.0, float("nan")))
