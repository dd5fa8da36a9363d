"""Solving unit constraints: propagation by priority, and blame on a contradiction.

A constraint (:class:`_Need`) says two forms (:class:`~bondgraph.units.exprdim._Form`:
dimensions with unknowns) are equal. :meth:`_Solver.propagate` solves every constraint
left with one unknown, by priority, to a fixpoint; :meth:`_Solver.solve` blames the
element whose constraints, left out, leave the fewest contradictions.

Examples
--------
>>> from bondgraph.units.exprdim import _known, _unknown
>>> from bondgraph.units.dimension import _V, _A
>>> s = _Solver()
>>> R = _unknown("param", "R")
>>> s.needs.append(_Need(0, R * _known(_A), _known(_V), "R", None, None))
>>> s.solve(); s.value(R)
Dimension('ohm')
"""
from __future__ import annotations

from fractions import Fraction

from ..errors import ModelError
from .dimension import DIMENSIONLESS

__all__ = []


class _Need:
    """``lhs == rhs``, ``message(lhs, rhs)`` says what is wrong, for ``owner`` at
    ``source``. Solved by ``prio``: 0 sources, 1 storages and derived parameters, 2
    two-ports, 3 the rest (resistors, laws, initial values, switches): each bond's units
    come from the elements on it before a two-port carries them across."""

    __slots__ = ("prio", "lhs", "rhs", "owner", "source", "message")

    def __init__(self, prio, lhs, rhs, owner, source, message):
        self.prio, self.lhs, self.rhs, self.owner = prio, lhs, rhs, owner
        self.source, self.message = source, message


def _substitute(form, values):
    """``form`` with the unknowns solved in ``values`` put in: (known part, free unknowns)."""
    const, free = form.const, {}
    for k, c in form.coef.items():
        if k in values:
            const = const * values[k] ** c
        else:
            free[k] = c
    return const, free


def _residual(n, values):
    """``lhs/rhs`` of the constraint ``n``, substituted: (known part, free unknowns)."""
    return _substitute(n.lhs / n.rhs, values)


class _Solver:
    """The constraints ``needs``, the unknowns' ``values`` once solved, who set each one
    (``prov``: provenance), and the ``errors`` found."""

    def __init__(self):
        self.needs, self.errors, self.values, self.prov = [], [], {}, {}

    def value(self, form):
        """The dimension of ``form`` with the solved unknowns put in, None if one is not."""
        const, free = _substitute(form, self.values)
        return None if free else const

    def propagate(self, skip=frozenset()):
        """Solve every constraint left with one unknown, by priority, to a fixpoint
        (constraints of the owners in ``skip`` left out): (values, provenance, failed)."""
        values, prov, failed, done = {}, {}, [], set()
        for phase in (0, 1, 2, 3):
            active = [n for n in self.needs if n.prio <= phase and n.owner not in skip]
            changed = True
            while changed:
                changed = False
                for n in active:
                    if id(n) in done:
                        continue
                    const, free = _residual(n, values)
                    if len(free) > 1:
                        continue
                    done.add(id(n))
                    if free:
                        (k, c), = free.items()
                        values[k], prov[k] = const ** (Fraction(-1) / c), n.owner
                        changed = True
                    elif not const.dimensionless:
                        failed.append(n)
        return values, prov, failed

    def solve(self):
        """Propagate; on a contradiction, blame the element whose constraints, left out,
        leave the fewest (the one that disagrees with its neighbours, not each of them),
        a few times over, and report it against the units the rest of the model gives."""
        values, prov, failed = self.propagate()
        owners = {}
        for i, n in enumerate(self.needs):
            rank = owners.get(n.owner, (0, 0))
            owners[n.owner] = (max(rank[0], n.prio), i)  # in a tie, blame resistors first
        blamed = []
        for _ in range(4):
            if not failed:
                break
            suspects = {n.owner for n in failed}
            for n in self.needs:      # ... and whoever set the units they disagree with
                if n.owner in suspects or n in failed:
                    suspects |= {prov[k] for k in (n.lhs / n.rhs).coef if k in prov}
            best = min(((self.propagate(frozenset(blamed) | {o}), o) for o in suspects),
                       key=lambda r: (len(r[0][2]), tuple(-x for x in owners[r[1]])))
            if len(best[0][2]) >= len(failed):
                break
            blamed.append(best[1])
            values, prov, failed = best[0]
        self.values, self.prov = values, prov
        for n in self.needs:
            if n.owner in blamed:
                const, free = _residual(n, values)
                if not free and not const.dimensionless:
                    failed.append(n)
        for n in sorted(failed, key=self.needs.index):
            self.report(n, _residual(n, values)[0])

    def report(self, n, residual):
        a, b = self.value(n.lhs), self.value(n.rhs)
        if a is None or b is None:      # unknowns that cancel: show what is left over
            a, b = residual, DIMENSIONLESS
        self.errors.append(ModelError(n.message(a, b), source=n.source, element=n.owner))
