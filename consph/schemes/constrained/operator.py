"""The multiplier operator of the constrained step, applied matrix-free.

The Schur complement of the constrained step (Bodin, Lacoursiere & Servin 2012, Sec. 4; Ellero et
al. 2007, Sec. 3)::

    A = (dt^2 / 2) J M^-1 J^T + eps I          (constraint rows x constraint rows, dimensionless)

applied as u = M^-1 J^T lam (one gather sweep over the moving rows), then J u (one gather sweep
over the constraint rows).  The kernel is evaluated once per operator:
:func:`consph.schemes.constrained.constraints.pair_gradients` stores G_jk = grad_j W_jk / rho0 for the
pairs within the support, and the products (:func:`~consph.schemes.constrained.constraints.minv_jt_pairs`,
:func:`~consph.schemes.constrained.constraints.j_pairs`) only multiply and add (docs/decisions.md,
'Pair gradients').  J J^T is formed only for the OSQP reference solver of small unilateral
problems (:meth:`Operator.explicit`).

eps: a compliance regularisation (Bodin et al. 2012 regularise their constraints the same way),
eps = eps_rel mean(diag A).  It makes A positive definite when J^T has (near-)null vectors: in
fully periodic scenes the constant vector (sum_j sigma_j cannot change to first order on a
lattice) and the checkerboard modes (lam alternating between lattice neighbours; J^T lam = 0 by
symmetry of the kernel gradients).  In fully periodic scenes the mean is also projected out of
rhs, iterates and preconditioned residuals (consph.schemes.constrained.krylov).

References
----------
- Ellero, M., Serrano, M. & Espanol, P. (2007), J. Comput. Phys. 226, 1731-1752.
- Bodin, K., Lacoursiere, C. & Servin, M. (2012), Constraint fluids, IEEE TVCG 18(3), 516-526.
"""
import numpy as np
import scipy.sparse as sp
from numba import njit

from consph.schemes.constrained.constraints import j_pairs, minv_jt_pairs, pair_gradients


class Operator:
    """A = coef J M^-1 J^T + eps I at frozen neighbour lists ``nl`` (see module docstring).

    Parameters
    ----------
    nf : int         fluid particles (the moving rows)
    nc : int or None constraint rows (default nf; N when walls carry constraints)
    kernel, h, dim   kernel, smoothing length (m), dimension
    nl               CSR neighbour lists (consph.sph.neighbours)
    m : (N,)         masses (kg)
    rho0 : float     constraint rest density (kg/m^3)
    coef : float     dt^2 / 2 (s^2)
    project : bool   remove the mean (fully periodic scenes)
    eps_rel, eps     the regularisation eps = eps_rel mean(diag J M^-1 J^T coef), or ``eps`` (1/J) itself
    counts : (nc,) or None  the rows' pair numbers within the support at these lists and positions (the summation
                     density's, consph.schemes.constrained.constraints.density), or None: counted here
    ju : (u, out) or None  also out (nc,) = J u for velocities u (m/s), from the same pass (pair_gradients)
    held : int or None  walls at rest for good: rows from ``held`` on store no columns from ``held`` on (exact
                     zeros in every use; pair_gradients), the ``held`` the counts were taken with
    """

    def __init__(self, nf, kernel, h, dim, nl, m, rho0, coef, project, nc=None, eps_rel=1e-6, eps=None,
                 counts=None, ju=None, held=None):
        self.n_moving = nf                        # the fluid rows: the columns of J (times dim)
        nc = nf if nc is None else nc
        self.n_rows = nc                          # the constraint rows: the rows of A
        self.kernel, self.h, self.dim = kernel, h, dim
        self.nl, self.m, self.rho0, self.coef = nl, m, rho0, coef
        self.project = project
        # the pair gradients and the diagonal in one pass (``counts``: the rows' pair numbers, from the summation
        # density at the same positions, or None; ``ju``: J u from the same pass, or None)
        self.gptr, self.gidx, self.gvec, d = pair_gradients(nc, kernel, h, nl, rho0, dim, m, coef, self.n_moving,
                                                            counts=counts, ju=ju, held=held)
        self.eps = eps_rel * float(np.mean(d)) if eps is None else float(eps)
        self.diag = d + self.eps
        self._tmp = np.empty((self.n_moving, dim))

    def args(self):
        return (self.n_rows, self.n_moving, self.gptr, self.gidx, self.gvec, self.m, self.coef, self.eps,
                self.project)

    def matvec(self, x):
        out = np.empty(self.n_rows)
        _matvec(*self.args(), x, self._tmp, out)
        return out

    def explicit(self, J):
        """The sparse matrix coef J M^-1 J^T + eps I (CSC), ``J`` the sparse Jacobian at the same lists
        (consph.schemes.constrained.constraints.jacobian): for OSQP and dense oracles.  Without the mean-mode
        projection of fully periodic scenes (``project``), which :meth:`matvec` applies."""
        minv = np.repeat(1.0 / self.m[:self.n_moving], self.dim)
        A = self.coef * (J @ sp.diags(minv) @ J.T)
        return sp.csc_matrix(A + self.eps * sp.identity(self.n_rows))


@njit(cache=True)
def _remove_mean(x):
    s = 0.0
    for j in range(x.size):
        s += x[j]
    s /= x.size
    for j in range(x.size):
        x[j] -= s


@njit(cache=True)
def _matvec(nc, nmove, gptr, gidx, gvec, m, coef, eps, project, x, tmp, out):
    """out = coef J M^-1 J^T x + eps x on the ``nc`` constraint rows (mean removed if ``project``), from the
    pair gradients; ``nmove``: the moving rows (tmp (nmove, dim) scratch)."""
    minv_jt_pairs(nmove, nc, gptr, gidx, gvec, m, x, tmp)
    j_pairs(nc, nmove, gptr, gidx, gvec, m, tmp, out)
    for j in range(nc):
        out[j] = coef * out[j] + eps * x[j]
    if project:
        _remove_mean(out)


