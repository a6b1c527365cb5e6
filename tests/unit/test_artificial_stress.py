"""Monaghan's (2000) artificial stress (consph.sph.terms.ArtificialStress): against a brute-force double loop of
its pair form, zero where no pressure is negative, equal and opposite between each pair (linear momentum kept)."""
import numpy as np

from consph.sph import scene as sc
from consph.sph.neighbours import build
from consph.sph.rates import fluid_rates
from consph.sph.terms import ArtificialStress, RatesContext, pack_rates


def _scene(stress):
    b = sc.SceneBuilder(dim=2, dx=0.1, rho0=1000.0)
    b.add_block([0.0, 0.0], [1.0, 1.0])
    return b.build(box=([0.0, 0.0], [1.0, 1.0]), periodic=(True, True), terms=[stress] if stress else [],
                   h_factor=1.3, kernel="cubic_spline", u_ref=1.0)


def _acc(scene, x, p, rho):
    nf = scene.particles.n_fluid
    terms = pack_rates(scene, RatesContext(1000.0, 10.0, nf, 2), pressure=np.zeros(1))
    nl = build(x, scene.box, scene.support, split_at=nf)
    acc, drho = np.zeros((nf, 2)), np.zeros(nf)
    fluid_rates(nf, scene.pair_space(), nl, x, np.zeros_like(x), np.zeros_like(x), rho, p, scene.particles.m, terms,
                acc, drho)
    return acc


def test_the_stress_against_a_brute_force_loop_and_its_pairs_equal_and_opposite():
    with_s, without = _scene(ArtificialStress(0.2)), _scene(None)
    rng = np.random.default_rng(1)
    x = with_s.particles.x + 0.15 * 0.1 * rng.standard_normal(with_s.particles.x.shape)
    x %= 1.0
    n = x.shape[0]
    rho = 1000.0 * (1.0 + 0.01 * rng.standard_normal(n))
    p = -50.0 + 100.0 * rng.random(n)                    # tension at most particles, compression at some
    m = with_s.particles.m
    d = _acc(with_s, x, p, rho) - _acc(without, x, p, rho)
    k, h, dx = with_s.kernel, with_s.h, with_s.dx
    R = 0.2 * np.maximum(-p, 0.0) / rho ** 2
    ref = np.zeros_like(d)
    for a in range(n):
        r = x[a] - x
        r -= np.round(r)                                  # the periodic image
        dist = np.linalg.norm(r, axis=1)
        near = (dist > 0) & (dist < k.support * h)
        f = k.W(dist[near], h, 2) / k.W(dx, h, 2)
        grad = (k.dWdr(dist[near], h, 2) / dist[near])[:, None] * r[near]
        ref[a] = np.sum((-m[near] * (R[a] + R[near]) * f ** 4)[:, None] * grad, axis=0)
    assert np.max(np.abs(d - ref)) <= 1e-10 * np.max(np.abs(ref)) and np.max(np.abs(ref)) > 0
    assert abs(np.sum(m[:, None] * d, axis=0)).max() <= 1e-12 * np.sum(m[:, None] * np.abs(d))
    # no negative pressure: no stress
    q = np.abs(p)
    assert np.array_equal(_acc(with_s, x, q, rho), _acc(without, x, q, rho))
