"""The constrained scheme: a family of formulations that share one base (:mod:`.base`: state, rows,
walls, pressure, record, checkpoints) and one constraint solver (:mod:`.constraint_solver`).

A formulation is one module holding its step and its solves, and one line in :data:`FORMULATIONS`
(lazy: the name resolves to its class on first use).  ``formulation`` (a ``--set`` name) chooses it;
:meth:`consph.schemes.constrained.base.Constrained.build` builds it.
"""
from consph.registry import Registry

FORMULATIONS = Registry("formulation", {
    "projection": "consph.schemes.constrained.projection:Projection",
    "spook": "consph.schemes.constrained.spook:Spook",
    "df": "consph.schemes.constrained.df:DF",
    "df_trapezoidal": "consph.schemes.constrained.df:DFTrapezoidal",
    "df_lps": "consph.schemes.constrained.df:DFLPS",
})
