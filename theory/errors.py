"""One exception family for the whole harness.

Every concrete error also subclasses the built-in it resembles, carries structured fields and
builds its message in ``__str__`` (the pattern of ``pint/errors.py``).  The command line turns
a :class:`ShearbandError` into a one-line message and exit code 2.
"""

from __future__ import annotations


class ShearbandError(Exception):
    """Base class of every error raised on purpose by theory, dem and comparison."""


class ParameterError(ShearbandError, ValueError):
    """A parameter is missing, unknown, of the wrong type or out of its allowed range."""

    def __init__(self, name: str, value=None, allowed: str = "", where: str = ""):
        self.name = name
        self.value = value
        self.allowed = allowed
        self.where = where
        super().__init__(name, value, allowed, where)

    def __str__(self) -> str:
        where = f"{self.where}: " if self.where else ""
        got = "" if self.value is None else f" (got {self.value!r})"
        return f"{where}{self.name}: {self.allowed}{got}"


class SolverError(ShearbandError, RuntimeError):
    """A computation that cannot proceed (used where returning a status is impossible)."""

    def __init__(self, status: str, message: str):
        self.status = status
        self.message = message
        super().__init__(status, message)

    def __str__(self) -> str:
        return f"{self.status}: {self.message}"
