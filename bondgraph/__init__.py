"""Bond-graph modelling language and compiler.

Pipeline, one stage per module, each taking and returning plain data::

    Model / yamlio.load  ->  graph.build_graph  ->  causality.assign_causality
    ->  equations.derive_mode  ->  codegen.generate  ->  solvers  ->  SimResult + Ledger

Examples
--------
>>> from bondgraph import Model, simulate
>>> m = Model("rl"); m.parameters(V=1.0, R=2.0, L=0.1)
>>> _ = m.Se("V", "V"); _ = m.R("R", "R"); _ = m.I("L", "L"); _ = m.junction1("j")
>>> m.bonds("V -> j", "j -> R", "j -> L")
>>> res = simulate(m.spec(), t_end=1.0)
>>> round(float(res["L.f"][-1]), 6)   # V/R
0.5
"""
from .causality import Causality, StorageCausality, assign_causality
from .equations import ModeEquations, derive, derive_mode
from .errors import (AlgebraicLoopError, BondGraphError, CausalityConflict, DerivationError,
                     ExpressionError, ModelError, ModelErrors, Source)
from .graph import BondGraph, build_graph
from .model import Model, ModelSpec
from .simulate import compile_model, simulate
from .yamlio import load, loads

__all__ = ["Model", "ModelSpec", "load", "loads", "build_graph", "BondGraph",
           "assign_causality", "Causality", "StorageCausality", "derive", "derive_mode",
           "ModeEquations", "compile_model", "simulate", "BondGraphError", "ModelError",
           "ModelErrors", "ExpressionError", "CausalityConflict", "AlgebraicLoopError",
           "DerivationError", "Source"]
