"""Errors of the Modelica exchange.

All derive from :class:`ModelicaError` (an :class:`ffcore.errors.FFCoreError`
and a :class:`ValueError`), so the CLI reports them as one line and exits 2.
Where a place in the source is known the message starts with
``FILE:LINE:COLUMN:`` (1-based), as compilers print it.
"""

from __future__ import annotations

from ffcore.errors import FFCoreError

__all__ = [
    "ModelicaError",
    "ModelicaSyntaxError",
    "UnsupportedConstructError",
    "NonlinearModelError",
    "NotSISOError",
    "MissingValueError",
    "ClassNotFoundError",
    "StructureError",
    "LibraryVersionError",
    "CompilerError",
    "where",
]


def where(filename: str, line: int | None, col: int | None = None) -> str:
    """``file:line:col: `` (or less when line/col are unknown)."""
    if line is None:
        return f"{filename}: "
    return f"{filename}:{line}:{col}: " if col is not None else f"{filename}:{line}: "


class ModelicaError(FFCoreError, ValueError):
    """A Modelica file cannot be read, understood or written as asked."""


class ModelicaSyntaxError(ModelicaError):
    """The text does not parse with the Modelica grammar (message gives line and column)."""

    def __init__(self, message: str, *, line: int, column: int):
        super().__init__(message)
        self.line = line
        self.column = column


class UnsupportedConstructError(ModelicaError):
    """Valid Modelica that the importer does not translate (named with its line)."""


class NonlinearModelError(ModelicaError):
    """The equations are not linear in the variables (the offending term is named)."""


class NotSISOError(ModelicaError):
    """The model has no input or output, or more than one of either."""


class MissingValueError(ModelicaError):
    """A parameter the model needs has no value."""


class ClassNotFoundError(ModelicaError, LookupError):
    """The class asked for (or a class the model uses) is not defined."""


class StructureError(ModelicaError):
    """The equations do not determine the variables (wrong count, singular, higher index)."""


class LibraryVersionError(ModelicaError):
    """The library on the path is not the version the model's ``uses`` annotation names."""


class CompilerError(ModelicaError):
    """The Modelica compiler (rumoca) could not compile the model, or is not installed."""
