"""Errors raised by the analysis package.

Every message names the thing that is wrong, the offending values and what was expected, e.g.
``AnalysisError: column 'rating' has values outside 0..4: [5, 7]``.
"""

from __future__ import annotations

__all__ = ["AnalysisError", "DesignError", "NoResponsesError", "SchemaError"]


class AnalysisError(ValueError):
    """Base class for every error raised by :mod:`analysis` (a ``ValueError`` subclass)."""


class SchemaError(AnalysisError):
    """The responses table does not follow the ``responses`` contract (docs/exported-data.md)."""


class NoResponsesError(SchemaError):
    """The responses table has its columns but no rows: nobody has answered yet."""


class DesignError(AnalysisError):
    """The data do not form the requested ANOVA design (empty cell, incomplete subject, ...)."""
