"""Still water in a tank: one scene builder, two presets.

Adami, Hu & Adams (2012), Sec. 4.1 (hydrostatic water column): a tank 2 m long and
1 m high, open top, water at rest to the depth H = 0.9 m, g = 9.81 m/s^2, rho0 =
1000 kg/m^3.  Resolution N = particles across the depth (dx = H / N); the tank length
is rounded to a whole number of dx (within dx / 2 of 2 m).  The walls are Adami et
al. (2012) particles, enough layers to fill the kernel support.  T = t sqrt(g / H).

- ``hydrostatic``: the fluid on the lattice.
- ``still-water-perturbed``: every fluid particle displaced by 0.1 dx in a random
  direction (``seed``, 0 by default), then clipped into the tank.

Start (default, ``ramp_T = 5``): the fluid at rest at p = 0 with gravity ramped in over
0 <= T <= ramp_T (Gravity.ramp, a half-cosine).  ``--set ramp_T=0``: at rest with the
hydrostatic pressure rho0 g (H - y) (WCSPH: its Tait density; constrained: its
multipliers) under full gravity, already the equilibrium.  The reference pressure is
rho0 g(t) (H - y) with the ramped g(t).

Measures (at T = 5, 10, 25 and t_end; the name carries the time, e.g. ``_t15.1``),
with the reference p_ref(y) = rho0 g (H - y), H the initial depth (the weight of the
column per unit width, whatever the compression), relative to rho0 g H, over the
fluid particles below y_s - 3h, y_s the measured surface height:

- ``p_err_max_below3h``: max_a |p_a - p_ref(y_a)| / (rho0 g H), per particle;
- ``p_err_rms_below3h``: its root mean square;
- ``p_err_rowavg_max_below3h``: max over rows (bins dx high) of |mean p - mean p_ref|,
  the row-averaged variant that removes particle-scale noise (e.g. a checkerboard);
- ``p_err_filtered_max_below3h``: max_a |p_f(y_a) - p_ref(y_a)| / (rho0 g H) with p_f the
  linear moving-least-squares fit of the pressure (consph.analysis.pressure_filter), which keeps
  linear fields and filters the multipliers' checkerboard null mode (it exerts no force);
  ``p_err_filtered_rms_below3h`` and ``p_err_filtered_rowavg_max_below3h`` likewise;
- ``Ek_over_Ep``: kinetic energy over the column's potential energy rho0 g H^2 L / 2;
- ``surface_std_over_dx`` and ``surface_range_over_dx``: the surface heights (in each
  column of width dx, the highest fluid centre + dx/2) about their mean, and max - min;
- ``surface_drop_over_dx``: (H - mean surface height) / dx (compression of the column);
- ``n_outside_tank``: fluid particles whose centre lies outside the tank walls
  (x < 0, x > L or y < 0); any raises RunFailed("wall penetration") at a record time.

WCSPH defaults: c0 = 10 sqrt(g H), alpha = 0.1, delta = 0 (reasons in TankParams).
The constrained scheme's constraint rho / rho0_c - 1 <= 0 uses rho0_c = the summation
density of the most interior fluid particle of the initial lattice
(consph.schemes.constrained.constraints.reference_density; 999.947 kg/m^3 at N = 20, cubic spline, h = 1.3 dx;
``rho0_constraint`` in metrics.json params); its pressure is lam rho0_c / m.  The
reference rho0 g (H - y) uses the nominal rho0 = 1000 kg/m^3, the mass per particle.
Resolution 20 by default (the run time: docs/decisions.md, 'Tanks: resolution 20 and status',
which also gives the measured status of both schemes).  The constrained scheme applies the
declared artificial viscosity with c = c0_factor u_ref
(consph.schemes.constrained.params.ConstrainedParams.av_speed), the same numerical
viscosity as WCSPH; without it the still column never comes to rest (docs/decisions.md,
'Artificial viscosity in the constrained scheme').

References
----------
- Adami, S., Hu, X.Y. & Adams, N.A. (2012), A generalized wall boundary condition for
  smoothed particle hydrodynamics, J. Comput. Phys. 231, 7057-7075.
- Molteni, D. & Colagrossi, A. (2009), A simple procedure to improve the pressure
  evaluation in hydrodynamic context using the SPH, Comput. Phys. Commun. 180, 861-872.
- Antuono, M., Colagrossi, A. & Marrone, S. (2012), Numerical diffusive terms in
  weakly-compressible SPH schemes, Comput. Phys. Commun. 183, 2570-2580.
"""
import math
from dataclasses import dataclass

import numpy as np

from consph.analysis import analytic
from consph.errors import RunFailed, check_integer, check_range
from consph.sph.kernels import get_kernel
from consph.sph.particles import WALL, lattice
from consph.analysis.pressure_filter import filtered_pressure
from consph.sph.scene import Gravity, SceneBuilder
from consph.cases.base import Case, CaseParams, free_surface_terms, kinetic_energy

G, RHO0 = 9.81, 1000.0
DEPTH, TANK_L, TANK_H = 0.9, 2.0, 1.0


@dataclass(frozen=True)
class TankParams(CaseParams):
    """Tank parameters.  output_dT: spacing of the rows of timeseries.csv in T.
    ramp_T: gravity ramped in over T = t sqrt(g/H) in [0, ramp_T] (Gravity.ramp; the fluid starts
    at rest at p = 0); 0: the column starts in hydrostatic equilibrium under full g.  Default 5:
    the smaller WCSPH pressure error (docs/decisions.md, 'Tanks: gravity ramp (ramp_T = 5)').

    WCSPH defaults (c0 = 10 sqrt(g H)):
    delta = 0 (no delta-SPH): the Molteni & Colagrossi (2009) term (consph.sph.pairs) drives
    the density towards uniform, removing the hydrostatic density gradient near the floor
    (Antuono et al. 2012 add a hydrostatic correction, not implemented here;
    docs/decisions.md, 'Tanks: no delta-SPH').  alpha = 0.1: with the dam breaks' 0.02 the
    column never comes to rest (docs/decisions.md, 'Tanks: artificial viscosity alpha = 0.1').
    """
    alpha: float = 0.1
    delta: float = 0.0
    output_dT: float = 0.5
    ramp_T: float = 5.0
    dim: int = 2
    width: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        check_range("output_dT", self.output_dT, 1e-3, 100.0)
        check_range("ramp_T", self.ramp_T, 0.0, 50.0)
        check_integer("dim", self.dim, 2, 3)
        check_range("width", self.width, 0.0, 10.0, lo_open=True)


class Tank(Case):
    Params = TankParams
    default_scheme = "constrained"
    default_resolution = 20
    perturb = 0.0             # random displacement of the fluid particles, in dx
    T_end = 50.0

    def t_of_T(self, T):
        return T / math.sqrt(G / DEPTH)

    def T_of(self, t):
        return t * math.sqrt(G / DEPTH)

    def default_t_end(self, params):
        return self.t_of_T(self.T_end)

    def scene(self, p, resolution):
        n = self.check_resolution(resolution)
        dx = DEPTH / n
        layers = math.ceil(get_kernel(p.kernel).support * p.h_factor - 1e-9)
        nx = round(TANK_L / dx)
        length = nx * dx
        d = p.dim
        across = [round(p.width / dx) * dx] if d == 3 else []
        b = SceneBuilder(dim=d, dx=dx, rho0=RHO0)
        x = lattice([0.0] * d, [length, n * dx] + across, dx)
        if self.perturb > 0:
            x = self._perturbed(x, p.seed, dx, [length, None] + across)
        b.add_particles(x)
        b.add_wall_box([0.0] * d, [length, TANK_H] + across, layers=layers, kind=WALL)
        terms = free_surface_terms(p, G, ramp=self.t_of_T(p.ramp_T), dim=d)
        t = layers * dx
        s = b.build(box=([-t] * d, [length + t, 2.0 * TANK_H] + [a + t for a in across]), periodic=(False,) * d,
                    terms=terms,
                    h_factor=p.h_factor, kernel=p.kernel, u_ref=math.sqrt(G * DEPTH), name=self.name)
        pa = s.particles
        nf = pa.n_fluid
        if p.ramp_T == 0.0:      # started in equilibrium; with a ramp, at rest at p = 0 and rho = rho0
            pa.p[:nf] = analytic.hydrostatic_pressure(pa.x[:nf, 1], n * dx, G, RHO0)
        return s

    def _perturbed(self, x, seed, dx, extent):
        """Lattice ``x`` displaced by perturb * dx in random directions (uniform on the circle in 2D, the
        sphere in 3D), kept inside the tank of ``extent`` (length, None, width in 3D; m)."""
        x = x.copy()
        rng = np.random.default_rng(seed)
        if x.shape[1] == 2:
            phi = rng.uniform(0.0, 2.0 * np.pi, len(x))
            x += self.perturb * dx * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        else:
            u = rng.normal(size=x.shape)
            x += self.perturb * dx * u / np.linalg.norm(u, axis=1)[:, None]
        margin = 0.5 * dx * (1 - self.perturb)
        for a, e in enumerate(extent):
            x[:, a] = np.maximum(x[:, a], margin)
            if e is not None:
                x[:, a] = np.minimum(x[:, a], e - margin)
        return x

    # --- measures ------------------------------------------------------------------
    def depth(self, sim):
        return round(DEPTH / sim.scene.dx) * sim.scene.dx

    def length(self, sim):
        return round(TANK_L / sim.scene.dx) * sim.scene.dx

    def width(self, sim):
        """The tank's inner extent in z (m; 3D): its walls are as thick below 0 as beyond the width."""
        box = sim.scene.box
        return float(box.hi[2] + box.lo[2])

    def surface(self, sim):
        """Surface heights (m): in each column of width dx (dx x dx in 3D), the highest fluid centre + dx/2."""
        dx, nf = sim.scene.dx, sim.nf
        x, y = sim.x[:nf, 0], sim.x[:nf, 1]
        nx = round(TANK_L / dx)
        col = np.clip((x / dx).astype(np.int64), 0, nx - 1)
        ncol = nx
        if sim.scene.dim == 3:
            nz = round(self.width(sim) / dx)
            col = col * nz + np.clip((sim.x[:nf, 2] / dx).astype(np.int64), 0, nz - 1)
            ncol = nx * nz
        top = np.full(ncol, -np.inf)
        np.maximum.at(top, col, y)
        top = top[np.isfinite(top)]
        return top + 0.5 * dx

    def outside_mask(self, sim):
        """Fluid particles outside the tank (below the floor, beyond the end or side walls)."""
        x = sim.x[:sim.nf]
        out = (x[:, 0] < 0.0) | (x[:, 0] > self.length(sim)) | (x[:, 1] < 0.0)
        if sim.scene.dim == 3:
            out |= (x[:, 2] < 0.0) | (x[:, 2] > self.width(sim))
        return out

    def outside(self, sim):
        return int(np.count_nonzero(self.outside_mask(sim)))

    def g_now(self, sim):
        """Gravity (m/s^2) at sim.t, its ramp factor included: the reference rho0 g(t) (H - y)."""
        return G * sim.scene.term(Gravity).factor(sim.t)

    def pressure_errors(self, sim, ys, p):
        """(max, rms, row-averaged max) of |p - p_ref| / (rho0 g H) over the fluid below
        y_s - 3h, for the fluid pressures ``p`` (n_fluid,)."""
        s, nf = sim.scene, sim.nf
        H = self.depth(sim)
        y = sim.x[:nf, 1]
        below = y < ys - 3.0 * s.h
        err = (p - analytic.hydrostatic_pressure(y, H, self.g_now(sim), RHO0))[below] / (RHO0 * G * H)
        rows = np.floor(y[below] / s.dx).astype(np.int64)
        cnt = np.bincount(rows)
        ok = cnt > 0
        row_err = np.bincount(rows, weights=err)[ok] / cnt[ok]
        return float(np.max(np.abs(err))), float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(row_err)))

    def energies(self, sim):
        ek = kinetic_energy(sim)
        H = self.depth(sim)
        across = self.width(sim) if sim.scene.dim == 3 else 1.0        # 2D: per metre
        return ek, RHO0 * G * H * H * self.length(sim) * across / 2.0

    def measure(self, sim, p):
        tag = f"t{sim.t:.6g}"
        top = self.surface(sim)
        ys = float(np.mean(top))
        pr = sim.pressure()
        pmax, prms, prow = self.pressure_errors(sim, ys, pr[:sim.nf])
        # consph.analysis.pressure_filter: the linear-MLS fit, exact for linear fields, filters the
        # multipliers' null modes (no force)
        fmax, frms, frow = self.pressure_errors(sim, ys, filtered_pressure(sim, pr))
        ek, ep = self.energies(sim)
        dx = sim.scene.dx
        return {f"p_err_max_below3h_{tag}": pmax, f"p_err_rms_below3h_{tag}": prms,
                f"p_err_rowavg_max_below3h_{tag}": prow, f"p_err_filtered_max_below3h_{tag}": fmax,
                f"p_err_filtered_rms_below3h_{tag}": frms, f"p_err_filtered_rowavg_max_below3h_{tag}": frow,
                f"Ek_over_Ep_{tag}": ek / ep,
                f"surface_std_over_dx_{tag}": float(np.std(top) / dx),
                f"surface_range_over_dx_{tag}": float((top.max() - top.min()) / dx),
                f"surface_drop_over_dx_{tag}": (self.depth(sim) - ys) / dx,
                f"n_outside_tank_{tag}": self.outside(sim)}

    def output_times(self, p, t_end):
        return [self.t_of_T(T) for T in (5.0, 10.0, 25.0) if self.t_of_T(T) < t_end]

    def headline(self, p, t_end):
        return f"p_err_rowavg_max_below3h_t{t_end:.6g}"

    def series_times(self, p, t_end):
        k = int(math.floor(self.T_of(t_end) / p.output_dT + 1e-9))
        return [0.0] + [self.t_of_T(i * p.output_dT) for i in range(1, k + 1)]

    def record(self, sim, p):
        out = self.outside_mask(sim)
        n_out = int(np.count_nonzero(out))
        if n_out:
            x = sim.x[:sim.nf]
            a = int(np.nonzero(out)[0][0])
            raise RunFailed("wall penetration", sim.n_steps, sim.t, a,
                            f"{n_out} fluid particles outside the tank, e.g. at x = {x[a].tolist()}",
                            "reduce cfl; raise c0_factor (WCSPH) or tighten tol (constrained)")
        top = self.surface(sim)
        ys = float(np.mean(top))
        pr = sim.pressure()
        pmax, prms, prow = self.pressure_errors(sim, ys, pr[:sim.nf])
        frow = self.pressure_errors(sim, ys, filtered_pressure(sim, pr))[2]
        ek, ep = self.energies(sim)
        return {"t": sim.t, "T": self.T_of(sim.t), "Ek_over_Ep": ek / ep, "p_err_max_below3h": pmax,
                "p_err_rowavg_max_below3h": prow, "p_err_filtered_rowavg_max_below3h": frow, "surface_mean": ys,
                "surface_std_over_dx": float(np.std(top) / sim.scene.dx),
                "v_max": float(np.max(np.linalg.norm(sim.v[:sim.nf], axis=1)))}


class Hydrostatic(Tank):
    name = "hydrostatic"
    description = "still water in a 2 m x 1 m tank, depth 0.9 m (Adami et al. 2012); pressure vs rho0 g (H - y)"


class StillWaterPerturbed(Tank):
    name = "still-water-perturbed"
    description = "the hydrostatic tank with every fluid particle displaced randomly by 0.1 dx (seed)"
    perturb = 0.1
