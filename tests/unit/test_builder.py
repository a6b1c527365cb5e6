"""SceneBuilder helpers that know the physics (issue 16, item 3): wall layers from the kernel support,
a hydrostatic initial pressure, and clear errors."""
import numpy as np
import pytest

from consph.analysis import analytic
from consph.errors import ParameterError
from consph.sph import scene as sc


def _column(layers=None, pressure=None, kernel="cubic_spline", h_factor=1.3, n=10):
    H, dx = 1.0, 1.0 / n
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0, 0], [0.5, H])
    b.add_wall_box([0, 0], [1.0, 1.5 * H], layers=layers)
    t = 4 * dx
    return b.build(box=([-t, -t], [1.0 + t, 3 * H]), periodic=(False, False),
                   terms=[sc.Gravity((0, -9.81)), sc.Walls(), sc.FreeSurface()], h_factor=h_factor,
                   kernel=kernel, u_ref=3.0, pressure=pressure)


@pytest.mark.parametrize("kernel, h_factor, expected", [("cubic_spline", 1.3, 3), ("wendland_c2", 1.3, 3),
                                                         ("quintic_spline", 1.0, 3), ("cubic_spline", 2.0, 4)])
def test_default_wall_layers_fill_the_support(kernel, h_factor, expected):
    assert sc.SceneBuilder.wall_layers(kernel, h_factor) == expected
    auto, explicit = _column(None, kernel=kernel, h_factor=h_factor), _column(expected, kernel=kernel,
                                                                              h_factor=h_factor)
    assert np.array_equal(auto.particles.x, explicit.particles.x)
    s = auto
    wall = s.particles.x[s.particles.kind != 0]
    depth = -wall[:, 1].min()                      # the floor's wall layers reach one support below it
    assert depth + 0.5 * s.dx >= s.support - 1e-12 and depth - 0.5 * s.dx < s.support


def test_hydrostatic_initial_pressure():
    s = _column(pressure="hydrostatic")
    pa, nf = s.particles, s.particles.n_fluid
    ref = analytic.hydrostatic_pressure(pa.x[:nf, 1], 1.0, 9.81, 1000.0)
    assert np.allclose(pa.p[:nf], ref, rtol=1e-12, atol=1e-9)
    assert np.all(pa.p[nf:] == 0.0)


def test_hydrostatic_pressure_follows_each_column_surface():
    """Two columns of different heights side by side: each column's pressure is measured from its own top."""
    dx = 0.1
    b = sc.SceneBuilder(dim=2, dx=dx, rho0=1000.0)
    b.add_block([0, 0], [0.5, 1.0])
    b.add_block([0.5, 0], [1.0, 0.4])
    b.add_wall_box([0, 0], [1.0, 1.5])
    s = b.build(box=([-0.4, -0.4], [1.4, 3.0]), periodic=(False, False),
                terms=[sc.Gravity((0, -9.81)), sc.Walls(), sc.FreeSurface()], h_factor=1.3,
                kernel="cubic_spline", u_ref=3.0, pressure="hydrostatic")
    pa, nf = s.particles, s.particles.n_fluid
    x, y = pa.x[:nf, 0], pa.x[:nf, 1]
    H = np.where(x < 0.5, 1.0, 0.4)
    assert np.allclose(pa.p[:nf], 1000.0 * 9.81 * (H - y), rtol=1e-12, atol=1e-9)


def test_builder_refuses_bad_input():
    with pytest.raises(ParameterError, match="layers"):
        _column(layers=0)
    with pytest.raises(ParameterError, match="pressure"):
        _column(pressure=np.zeros(3))
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0, 0], [1, 1])
    with pytest.raises(ParameterError, match="pressure"):
        b.build(box=([0, 0], [1, 1]), periodic=(True, True), terms=[], h_factor=1.3, kernel="cubic_spline",
                u_ref=1.0, pressure="hydrostatic")
