"""The energy ledger: what each element supplied, dissipated or stored.

Supplied and dissipated energies are the solver's own integrals of power
(extra states ``E[...]``, exact on the exact engine); stored energy is each
storage's energy function at the ends of the window. The balance residual is
``sum(supplied) - sum(dissipated) - sum(change in storage)``, which sits at
the solver's tolerance when the run is correct. Energy lost in state jumps
(a switch that forces an inductor current to zero) is a separate,
named entry, never dropped.

Examples
--------
>>> led = Ledger(0.0, 1.0, {"V": 2.0}, {"R": 1.5}, {"C": 0.5}, {})
>>> led.residual
0.0
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

__all__ = ["Ledger"]


@dataclass(frozen=True)
class Ledger:
    """Energy bookkeeping over ``[t0, t1]`` (joules, or the model's energy unit)."""

    t0: float
    t1: float
    supplied: Mapping[str, float]
    dissipated: Mapping[str, float]
    stored: Mapping[str, float]           # change in stored energy
    jumps: Mapping[str, float] = field(default_factory=dict)   # lost in state resets
    #: averaged models in discontinuous conduction: energy in the current's ripple that the
    #: averaged states do not hold (its change; zero over a periodic steady state)
    averaging: Mapping[str, float] = field(default_factory=dict)

    @property
    def total_supplied(self) -> float:
        return float(sum(self.supplied.values()))

    @property
    def total_dissipated(self) -> float:
        return float(sum(self.dissipated.values()) + sum(self.jumps.values()))

    @property
    def total_stored(self) -> float:
        return float(sum(self.stored.values()) + sum(self.averaging.values()))

    @property
    def residual(self) -> float:
        """supplied - dissipated - change in storage."""
        return self.total_supplied - self.total_dissipated - self.total_stored

    @property
    def scale(self) -> float:
        """Largest gross energy flow, to judge the residual against."""
        vals = [abs(v) for d in (self.supplied, self.dissipated, self.stored, self.jumps,
                                 self.averaging) for v in d.values()]
        return max(vals, default=0.0)

    def relative_residual(self) -> float:
        s = self.scale
        return abs(self.residual) / s if s > 0 else abs(self.residual)

    def as_dict(self) -> dict:
        return {"t0": self.t0, "t1": self.t1,
                "supplied": dict(self.supplied), "dissipated": dict(self.dissipated),
                "stored": dict(self.stored), "jumps": dict(self.jumps),
                **({"averaging": dict(self.averaging)} if self.averaging else {}),
                "total_supplied": self.total_supplied,
                "total_dissipated": self.total_dissipated,
                "total_stored": self.total_stored,
                "residual": self.residual, "relative_residual": self.relative_residual()}
