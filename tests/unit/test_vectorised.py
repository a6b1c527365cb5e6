"""The pair loops stay vectorised: on an AVX2 host the compiled RATES, density-gradient and wall-extrapolation
loops contain packed double-precision square roots and divisions on 256-bit (ymm) or, where LLVM picks 8 lanes
(AVX-512 hosts such as znver5), 512-bit (zmm) registers, which only a vectorised pair body has (each pair takes
one sqrt and one division; a scalar loop uses vsqrtsd / vdivsd on xmm).

Each loop is recompiled without the disk cache (numba cannot inspect cached code) for a small dam-break-like
scene with every term of the 2D dam break (pressure, viscosity, artificial viscosity, Antuono diffusion, walls,
the boundary force)."""
import re

import llvmlite.binding as llvm
import numpy as np
import pytest
from numba import njit

from consph.schemes.wcsph import WCSPH, WCSPHParams
from consph.sph import boundaries, rates
from consph.sph import scene as sc
from consph.sph.loops import PAIR_LOOP

AVX2 = "+avx2" in llvm.get_host_cpu_features().flatten().split(",")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not AVX2, reason="the packed-instruction check is written for AVX2 (ymm) hosts")]


def _scene():
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0, 0], [0.6, 0.6])
    b.add_wall_box([0, 0], [1.0, 1.0], layers=3)
    terms = [sc.Gravity((0, -9.81)), sc.Viscosity(1e-6), sc.Walls(), sc.FreeSurface(), sc.ArtificialViscosity(0.02),
             sc.DensityDiffusion(0.1, "antuono"), sc.WallRepulsion(1.0, 0.1)]
    return b.build(box=([-0.3, -0.3], [1.3, 2.0]), periodic=(False, False), terms=terms, h_factor=1.3,
                   kernel="cubic_spline", u_ref=1.0)


def _packed(asm, op):
    return len(re.findall(rf"\b{op}\s[^\n]*%[yz]mm", asm))


@pytest.mark.parametrize("module, name", [(rates, "_rates"), (rates, "_density_gradient"),
                                          (boundaries, "_extrapolate")])
def test_pair_loop_is_vectorised(monkeypatch, module, name):
    fresh = njit(**dict(PAIR_LOOP, cache=False))(getattr(module, name).py_func)
    monkeypatch.setattr(module, name, fresh)
    sim = WCSPH(_scene(), WCSPHParams(c0=10.0))        # its first RATES compiles the fresh loop
    sim.rates(np.zeros_like(sim.f), np.zeros_like(sim.drho))
    (asm,) = fresh.inspect_asm().values()
    assert _packed(asm, "vsqrtpd") > 0, f"{name}: no packed square root: the pair loop is not vectorised"
    if name != "_extrapolate":                          # the wall rows' Shepard sums need no per-pair division
        assert _packed(asm, "vdivpd") > 0, f"{name}: no packed division: the pair loop is not vectorised"
    assert _packed(asm, "vfmadd\\w*pd") + _packed(asm, "vmulpd") > 10
