"""Exception hierarchy.

Every error carries the fields a user needs to find the problem: the source
file, the line and the element. ``str(err)`` renders them as
``file:line: element 'name': message``.

Examples
--------
>>> err = ModelError("unknown element type 'Q'", source=Source("m.yaml", 4), element="Q1")
>>> str(err)
"m.yaml:4: element 'Q1': unknown element type 'Q'"
>>> isinstance(err, ValueError)
True
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Source", "BondGraphError", "ModelError", "ModelErrors", "ExpressionError",
    "CausalityConflict", "AlgebraicLoopError", "DerivationError",
]


@dataclass(frozen=True)
class Source:
    """Where a piece of a model came from: a file (or ``"<dsl>"``), a line and, for a
    problem in the file's text itself, a column (both 1-based).

    >>> str(Source("m.yaml", 4)), str(Source("m.yaml", 4, 12)), str(Source("m.yaml"))
    ('m.yaml:4', 'm.yaml:4:12', 'm.yaml')
    """

    file: str = "<dsl>"
    line: int | None = None
    column: int | None = None

    def __str__(self) -> str:
        if self.line is None:
            return self.file
        if self.column is None:
            return f"{self.file}:{self.line}"
        return f"{self.file}:{self.line}:{self.column}"


class BondGraphError(Exception):
    """Base of every error this package raises on purpose."""


class ModelError(BondGraphError, ValueError):
    """One problem with a model, located by ``source`` and ``element``."""

    def __init__(self, message: str, *, source: Source | None = None,
                 element: str | None = None):
        self.message = message
        self.source = source
        self.element = element
        super().__init__(self.__str__())

    def __str__(self) -> str:
        parts = []
        if self.source is not None:
            parts.append(str(self.source))
        if self.element is not None:
            parts.append(f"element '{self.element}'")
        parts.append(self.message)
        return ": ".join(parts)


class ModelErrors(ModelError):
    """Several problems found in one validation pass, reported together."""

    def __init__(self, errors: list[ModelError]):
        self.errors = list(errors)
        first = self.errors[0]
        super().__init__(first.message, source=first.source, element=first.element)

    def __str__(self) -> str:
        n = len(self.errors)
        head = f"{n} problem{'s' if n != 1 else ''} in the model:"
        return "\n".join([head] + ["  " + ModelError.__str__(e) for e in self.errors])


class ExpressionError(ModelError):
    """An expression that does not parse, or names something unknown."""

    def __init__(self, message: str, *, text: str = "", column: int | None = None,
                 source: Source | None = None, element: str | None = None):
        self.text = text
        self.column = column
        if column is not None and text:
            message = f"{message} in '{text}' at column {column + 1}"
        elif text:
            message = f"{message} in '{text}'"
        super().__init__(message, source=source, element=element)


class CausalityConflict(ModelError):
    """Two elements impose the same variable, e.g. two effort sources on one 0-junction."""

    def __init__(self, message: str, *, elements: tuple[str, ...] = (),
                 source: Source | None = None):
        self.elements = tuple(elements)
        super().__init__(message, source=source,
                         element=elements[0] if elements else None)


class AlgebraicLoopError(ModelError):
    """An algebraic loop the compiler cannot solve in closed form."""


class DerivationError(ModelError):
    """The equations of a mode cannot be derived (e.g. an underdetermined network)."""
