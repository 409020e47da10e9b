"""Exceptions with the exit status the CLI maps them to.

The library raises; only the CLI turns these into exit codes (2 for bad input, 3 for an
infeasible request or a solver failure). Messages are one line naming the field, the value
and what is allowed, or the diagnosis a user can act on.
"""

from __future__ import annotations


class GliderError(Exception):
    """Base class of the package's errors."""

    exit_code = 1


class InputError(GliderError, ValueError):
    """Bad input: a vehicle file, an argument or a data file (CLI exit status 2)."""

    exit_code = 2


class InfeasibleError(GliderError):
    """A request no admissible solution satisfies, or a solver failure (CLI exit status 3).

    ``result`` carries the (failed) result object when there is one, so that the CLI can
    still print its ``status`` and ``message`` in JSON.
    """

    exit_code = 3

    def __init__(self, message: str, result: object | None = None):
        super().__init__(message)
        self.result = result
