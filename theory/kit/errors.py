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
    """Base class of every error raised on purpose by theory, dem and comparison.

    A subclass passes its structured fields to this constructor by name: each is kept as an
    attribute and their values, in the order given, are the exception's ``args`` (as the built-in
    exceptions keep theirs).  Its one-line message is ``template`` filled from those attributes,
    or built in ``__str__`` where it is more than one sentence around the fields.
    """

    #: The exit code of the command line: 2 is bad input.
    exit_code = 2
    #: The message, formatted with the error's attributes (``"run folder {path}: {problem}"``).
    template = ""

    def __init__(self, *args, **fields):
        vars(self).update(fields)
        super().__init__(*args, *fields.values())

    def __str__(self) -> str:
        return self.template.format_map(vars(self)) if self.template else super().__str__()


class WorkError(ShearbandError):
    """The work failed although its input was allowed: the exit code is 1."""

    exit_code = 1


class SystemFailure(WorkError, OSError):
    """The system under the work failed (the file system, the launcher): ``cause`` is its words
    for the failure (``strerror``), ``errno`` its number when known; the other ``fields`` say what
    was attempted."""

    def __init__(self, cause: str, errno: int | None = None, **fields):
        vars(self).update(fields)
        self.cause = cause
        OSError.__init__(self, errno, cause)


class FileWriteError(SystemFailure):
    """A file or folder could not be written (no space, no permission, a read-only file system).

    ``path`` is the file the caller meant to write, ``cause`` the system's words for the
    failure (``strerror``); nothing of the file is left behind.
    """

    template = "cannot write {path}: {cause}"

    def __init__(self, path, cause: str, errno: int | None = None):
        super().__init__(cause, errno, path=str(path))


class ParameterError(ShearbandError, ValueError):
    """A parameter is missing, unknown, of the wrong type or out of its allowed range."""

    def __init__(self, name: str, value=None, allowed: str = "", where: str = ""):
        super().__init__(name=name, value=value, allowed=allowed, where=where)

    def __str__(self) -> str:
        where = f"{self.where}: " if self.where else ""
        got = "" if self.value is None else f" (got {self.value!r})"
        return f"{where}{self.name}: {self.allowed}{got}"


class SolverError(WorkError, RuntimeError):
    """A computation that cannot proceed (used where returning a status is impossible)."""

    template = "{status}: {message}"

    def __init__(self, status: str, message: str):
        super().__init__(status=status, message=message)
