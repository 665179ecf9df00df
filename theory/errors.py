"""One exception family for the whole harness.

Every concrete error also subclasses the built-in it resembles, carries structured fields and
builds its message in ``__str__`` (the pattern of ``pint/errors.py``).  The command line turns
a :class:`ShearbandError` into a one-line message and its ``exit_code``: 2 for bad input (the
default: a parameter, a scene, a file or folder given that is not what is allowed), 1 for a
:class:`WorkError`, a failure of the work itself (no convergence, LAMMPS, the launcher, the file
system).
"""

from __future__ import annotations


class ShearbandError(Exception):
    """Base class of every error raised on purpose by theory, dem and comparison."""

    #: The exit code of the command line: 2 is bad input.
    exit_code = 2


class WorkError(ShearbandError):
    """The work failed although its input was allowed: the exit code is 1."""

    exit_code = 1


class FileWriteError(WorkError, OSError):
    """A file or folder could not be written (no space, no permission, a read-only file system).

    ``path`` is the file the caller meant to write, ``cause`` the system's words for the
    failure (``strerror``); nothing of the file is left behind.
    """

    def __init__(self, path, cause: str, errno: int | None = None):
        self.path = str(path)
        self.cause = cause
        super().__init__(errno, cause)
        self.errno = errno

    def __str__(self) -> str:
        return f"cannot write {self.path}: {self.cause}"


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


class SolverError(WorkError, RuntimeError):
    """A computation that cannot proceed (used where returning a status is impossible)."""

    def __init__(self, status: str, message: str):
        self.status = status
        self.message = message
        super().__init__(status, message)

    def __str__(self) -> str:
        return f"{self.status}: {self.message}"
