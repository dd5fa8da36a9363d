"""Bond-graph modelling language and compiler.

Pipeline, one stage per module, each taking and returning plain data::

    Model / yamlio.load  ->  graph.build_graph  ->  causality.assign_causality
    ->  equations.derive_mode (one per mode)  ->  symbolic (generated code)
    ->  runtime (numeric, cached)  ->  validate  ->  solvers  ->  SimResult + Ledger

A model without switches is a switched model with one mode: every model runs
through the same driver, :func:`simulate`.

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
import importlib

_WHERE = {
    "Causality": "causality", "StorageCausality": "causality", "assign_causality": "causality",
    "ModeEquations": "equations", "derive": "equations", "derive_mode": "equations",
    "AlgebraicLoopError": "errors", "BondGraphError": "errors", "CausalityConflict": "errors",
    "DerivationError": "errors", "ExpressionError": "errors", "ModelError": "errors",
    "ModelErrors": "errors", "Source": "errors", "BondGraph": "graph", "build_graph": "graph",
    "Model": "model", "ModelSpec": "model", "compile_model": "compiler",
    "Compiler": "compiler", "simulate": "simulation", "JumpWarning": "simulation",
    "SimResult": "results", "validate": "validate", "load": "yamlio", "loads": "yamlio",
    "steady_state": "analysis", "SteadyState": "analysis", "AnalysisError": "analysis",
    "regeneration": "regen", "Regeneration": "regen", "paper_form": "paperform",
    "PaperForm": "paperform", "save": "modelfile_save", "dumps": "modelfile_save",
}


def __getattr__(name):
    """Import submodules on first use, so the command line starts fast."""
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bondgraph' has no attribute '{name}'")


__all__ = ["Model", "ModelSpec", "load", "loads", "build_graph", "BondGraph",
           "assign_causality", "Causality", "StorageCausality", "derive", "derive_mode",
           "ModeEquations", "compile_model", "Compiler", "simulate", "SimResult", "JumpWarning",
           "validate", "BondGraphError", "ModelError",
           "ModelErrors", "ExpressionError", "CausalityConflict", "AlgebraicLoopError",
           "DerivationError", "Source", "steady_state", "SteadyState", "AnalysisError",
           "regeneration", "Regeneration", "paper_form", "PaperForm", "save", "dumps"]
