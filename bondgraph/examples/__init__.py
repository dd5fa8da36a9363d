"""Example models written in the Python DSL."""
from .knee import TABLE_I, knee_full, knee_reduced

__all__ = ["TABLE_I", "knee_full", "knee_reduced"]
