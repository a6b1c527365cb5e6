"""Free-surface particles and their normals (Marrone et al. 2010), shared by both schemes.

Step 1 (Marrone et al. 2010, Sec. 2.1, Eqs. 2-3): the renormalisation matrix's inverse
M_a = sum_b (r_b - r_a) (x) grad_a W_ab V_b, symmetric since grad_a W_ab = F_ab r_ab; it is the identity
where the support is full and loses rank as the support empties, so its smallest eigenvalue lambda_a reads
about 1 inside, about 0.5 on a flat surface and 0 for a particle alone.  lambda <= 0.2: free surface;
lambda > 0.75: interior; between: a candidate for step 2.

Step 2 (Sec. 2.2, Eq. 5, and Sec. 3 in 3D): the normal n_a = nu / |nu|, nu = -M_a^-1 sum_b grad_a W_ab V_b
(pointing out of the fluid), and the scan region: a candidate is at the surface when no neighbour b lies in
the umbrella above it: within sqrt(2) h of r_a inside the cone of half-angle pi/4 about n_a, or beyond it
within h of T = r_a + h n_a.  (Marrone's 2D test of the near part, |n . (r_b - T)| + |tau . (r_b - T)| < h,
is that cone within sqrt(2) h: the diamond's vertex is r_a; the cone is the form that holds in 3D.)

Every listed neighbour counts, walls included: a particle against a wall has a full support and is not at the
free surface.  The kernel must reach 2 h (the scan region's extent): every kernel of consph.sph.kernels does.

Reference: Marrone, S., Colagrossi, A., Le Touze, D. & Graziani, G. (2010), Fast free-surface detection and
level-set function definition in SPH solvers, J. Comput. Phys. 229, 3652-3663.
"""
import numpy as np
from numba import njit

from consph.sph.kernels import gradient_factor, kernel_id, norm, w_q
from consph.sph.loops import PAIR_LOOP, over_rows
from consph.sph.neighbours import pair_delta
from consph.sph.rates import det3

SURFACE_LAMBDA = 0.2       # lambda at or below: free surface without the scan (Marrone et al. 2010, Sec. 2.1)
INTERIOR_LAMBDA = 0.75     # lambda above: interior without the scan (ibid.)
FULL_SUPPORT = 0.05        # the neighbours' mean offset, in supports, below which a support counts as full
# a fluid particle's place (``place``): at the free surface, inside near it (a support not full), inside (full)
SURFACE, NEAR, FULL = 0, 1, 2


def place(surface, offset):
    """(n,) int8 of SURFACE (``surface`` set), NEAR (not at the surface, ``offset`` >= FULL_SUPPORT: the kernel tail
    reaches past the surface) or FULL (the rest), from :func:`detect`'s outputs."""
    return np.where(surface, SURFACE, np.where(offset < FULL_SUPPORT, FULL, NEAR)).astype(np.int8)


def detect(n, kernel, h, dim, nl, vol, surface, normal, lam, x=None, offset=None):
    """Rows a < n (the fluid) of the lists ``nl`` (consph.sph.neighbours, built over every particle):
    ``surface`` (n,) bool True at the free surface, ``normal`` (n, dim) its outward unit normal (every row; 0 for
    a particle without neighbours), ``lam`` (n,) the smallest eigenvalue of M_a (1), written in place.
    ``vol`` (N,) the particles' volumes m / rho (m^dim); ``h`` (m); ``x`` (N, dim) the positions (m), by default
    those the lists were given (a Verlet list holds every pair within its radius at any positions it still covers).
    ``offset`` (n,) or None: also the kernel-weighted mean offset of the neighbours, |sum_b W_ab (r_b - r_a)| /
    sum_b W_ab (self included) over the support (m / m: in kernel supports), 0 in a uniform lattice however spaced,
    about half a support at a free surface (the position-divergence idea of Lee et al. 2008): whether the support is
    full, by geometry alone."""
    if kernel.support < 2.0:
        raise ValueError(f"kernel {kernel.name}: support {kernel.support} h < the scan region's 2 h")
    x0, im = nl.geometry()
    x = x0 if x is None else x
    assert len(im) == dim
    vol = np.ascontiguousarray(vol, dtype=np.float64)
    offset = np.empty(n) if offset is None else offset
    over_rows(_detect, 0, n, kernel.tag, h, norm(kernel_id(kernel.tag), dim, h) / h, nl.offsets, nl.indices, x,
              im, vol, surface, normal, lam, offset, kernel.support * h, SURFACE_LAMBDA, INTERIOR_LAMBDA)


@njit(**PAIR_LOOP)
def _detect(lo, hi, tag, h, c, offsets, indices, x, images, vol, surface, normal, lam, offset, support, lam_s,
            lam_i):
    """Both steps for rows lo .. hi-1 (a gather: row a writes only its own entries)."""
    nd = len(images)
    kid = kernel_id(tag)
    inv_h = 1.0 / h
    near2 = 2.0 * h * h                               # (sqrt(2) h)^2: the cone's reach
    for a in range(lo, hi):
        xa0 = x[a, 0]
        xa1 = x[a, 1] if nd > 1 else 0.0
        xa2 = x[a, 2] if nd > 2 else 0.0
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        g0 = g1 = g2 = 0.0
        sw = w_q(kid, 0.0, nd)                        # the kernel sum, self included, and its first moment
        o0 = o1 = o2 = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            b = indices[q]
            r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, b, images)
            r = np.sqrt(rsq)
            W = w_q(kid, r * inv_h, nd)
            sw += W
            o0 -= W * r0                                  # r_b - r_a = -r_ab
            o1 -= W * r1
            o2 -= W * r2
            FV = gradient_factor(kid, c, inv_h, r, 1.0 / r, nd) * vol[b]    # grad_a W_ab V_b = FV r_ab
            # (r_b - r_a) (x) grad_a W_ab V_b = -FV r_ab (x) r_ab
            m00 -= FV * r0 * r0
            m01 -= FV * r0 * r1
            m02 -= FV * r0 * r2
            m11 -= FV * r1 * r1
            m12 -= FV * r1 * r2
            m22 -= FV * r2 * r2
            g0 += FV * r0
            g1 += FV * r1
            g2 += FV * r2
        if nd == 1:
            m11 = m22 = 1.0
        elif nd == 2:
            m22 = 1.0
        la = _min_eigenvalue(m00, m01, m02, m11, m12, m22, nd)
        lam[a] = la
        offset[a] = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2) / (sw * support)
        # nu = -M^-1 g by Cramer's rule (M symmetric; as consph.sph.rates.density_gradient solves it); a singular M
        # (a particle alone, a line of particles): nu = -g
        if la > 1e-6:
            det = det3(m00, m01, m02, m01, m11, m12, m02, m12, m22)
            n0 = -det3(g0, m01, m02, g1, m11, m12, g2, m12, m22) / det
            n1 = -det3(m00, g0, m02, m01, g1, m12, m02, g2, m22) / det
            n2 = -det3(m00, m01, g0, m01, m11, g1, m02, m12, g2) / det
        else:
            n0, n1, n2 = -g0, -g1, -g2
        if nd < 3:
            n2 = 0.0
        if nd < 2:
            n1 = 0.0
        nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        inv = 1.0 / nn if nn > 0.0 else 0.0
        n0, n1, n2 = n0 * inv, n1 * inv, n2 * inv
        normal[a, 0] = n0
        if nd > 1:
            normal[a, 1] = n1
        if nd > 2:
            normal[a, 2] = n2
        # step 2: is any neighbour in the umbrella above a?  (d = r_b - r_a = -r_ab)
        covered = 0.0
        for q in range(offsets[a], offsets[a + 1]):
            b = indices[q]
            r0, r1, r2, rsq = pair_delta(xa0, xa1, xa2, x, b, images)
            dn = -(r0 * n0 + r1 * n1 + r2 * n2)
            in_cone = (dn > 0.0) & (2.0 * dn * dn > rsq)                  # angle to n below pi/4
            t0, t1, t2 = -r0 - h * n0, -r1 - h * n1, -r2 - h * n2        # r_b - T
            in_cap = t0 * t0 + t1 * t1 + t2 * t2 < h * h
            inside = in_cone if rsq < near2 else in_cap
            covered = max(covered, 1.0 if inside else 0.0)
        surface[a] = (la <= lam_s) | ((la <= lam_i) & (covered == 0.0) & (nn > 0.0))


@njit(cache=True, inline="always")
def _min_eigenvalue(m00, m01, m02, m11, m12, m22, nd):
    """The smallest eigenvalue of the symmetric matrix [[m00, m01, m02], [., m11, m12], [., ., m22]] of dimension
    ``nd`` (the leading block): closed forms, in 3D the trigonometric one (Smith 1961, Commun. ACM 4, 168)."""
    if nd == 1:
        return m00
    if nd == 2:
        half = 0.5 * (m00 + m11)
        dif = 0.5 * (m00 - m11)
        return half - np.sqrt(dif * dif + m01 * m01)
    p1 = m01 * m01 + m02 * m02 + m12 * m12
    qq = (m00 + m11 + m22) / 3.0
    a0, a1, a2 = m00 - qq, m11 - qq, m22 - qq
    p2 = a0 * a0 + a1 * a1 + a2 * a2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    if p == 0.0:
        return qq
    ip = 1.0 / p
    b00, b11, b22, b01, b02, b12 = a0 * ip, a1 * ip, a2 * ip, m01 * ip, m02 * ip, m12 * ip
    detb = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    rr = min(max(0.5 * detb, -1.0), 1.0)
    phi = np.arccos(rr) / 3.0
    return qq + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
