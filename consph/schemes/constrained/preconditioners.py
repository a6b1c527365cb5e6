"""The preconditioners of the equality solves, chosen by name (``precond``).

``solve(solver, op, b, x, tol)`` solves op x = b in place from ``x`` by preconditioned CG
(:func:`consph.schemes.constrained.krylov.cg`) and returns its iterations; ``qp(...)`` hands a
unilateral solve to the QP solver (the preconditioner does not enter MPRGP, which is
Jacobi-scaled: docs/decisions.md, 'Unilateral solves stay Jacobi-scaled MPRGP').

- ``jacobi``: Jacobi-PCG.
- ``schwarz``: additive Schwarz (:mod:`consph.schemes.constrained.schwarz`), built at the step's first
  solve on :attr:`SchwarzPrecond.grids` grids of blocks :attr:`SchwarzPrecond.block` spacings across
  and kept for the rest of the step (docs/decisions.md, 'Schwarz block size and grids').
- ``auto`` (default): Jacobi for the first :attr:`AutoPrecond.after` iterations of a solve; one still
  unconverged then builds the step's Schwarz preconditioner and continues from its iterate
  (docs/decisions.md, 'Schwarz per step, after schwarz_after iterations').

The three values were --set names (schwarz_block, schwarz_grids, schwarz_after) until retired.
"""
from consph.schemes.constrained.krylov import cg
from consph.schemes.constrained.schwarz import Schwarz


class JacobiPrecond:
    """Jacobi-PCG."""

    @staticmethod
    def solve(solver, op, b, x, tol):
        it, _ = cg(op, b, x, tol, solver.params.cg_max_iter, solver.sw)
        return it

    @staticmethod
    def qp(solver, qp, op, r, x0, tol):
        return qp.solve(solver, op, r, x0, tol)


class SchwarzPrecond(JacobiPrecond):
    """Additive Schwarz, built at the step's first solve and kept for the rest of the step."""
    block = 6.0         # the blocks' edge in particle spacings
    grids = 2           # block grids, the second shifted by half a block

    @classmethod
    def build(cls, solver, op):
        """The step's additive Schwarz preconditioner of ``op`` at the solver's current positions."""
        solver.sw = Schwarz(op, solver.x, solver.scene.dx, solver.scene.box, cls.block, cls.grids)

    @staticmethod
    def solve(solver, op, b, x, tol):
        if solver.sw is None:
            SchwarzPrecond.build(solver, op)
        it, _ = cg(op, b, x, tol, solver.params.cg_max_iter, solver.sw)
        return it


class AutoPrecond(JacobiPrecond):
    """Jacobi for the first ``after`` iterations of a solve, then the step's Schwarz preconditioner."""
    after = 20

    @classmethod
    def solve(cls, solver, op, b, x, tol):
        maxit = solver.params.cg_max_iter
        if solver.sw is not None:
            it, _ = cg(op, b, x, tol, maxit, solver.sw)
            return it
        it, res = cg(op, b, x, tol, min(cls.after, maxit))
        if res <= tol or it >= maxit:
            return it
        SchwarzPrecond.build(solver, op)
        it2, _ = cg(op, b, x, tol, maxit - it, solver.sw)
        return it + it2
