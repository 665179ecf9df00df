"""One exception family for the whole harness.

Every concrete error also subclasses the built-in it resembles, carries structured fields and
builds its message in ``__str__`` (the pattern of ``pint/errors.py``).  The command line turns
a :class:`ShearbandError` into a one-line message and its ``exit_code``: 2 for bad input (the
default: a parameter, a scene, a file or folder given that is not what is allowed), 1 for a
:class:`WorkError`, a failure of the work itself (no convergence, LAMMPS, the launcher, the file
system).
"""

from __future__ import annotations

import shlex
import string
from pathlib import Path


class ShearbandError(Exception):
    """Base class of every error raised on purpose by theory, dem and comparison.

    A subclass passes its structured fields to this constructor by name: each is kept as an
    attribute and their values, in the order given, are the exception's ``args`` (as the built-in
    exceptions keep theirs).  Its one-line message is ``template`` filled from those attributes,
    or built in ``__str__`` where it is more than one sentence around the fields.  An error with
    a template takes exactly the template's fields, by position in the template's order or by
    name, and needs no constructor of its own.
    """

    #: The exit code of the command line: 2 is bad input.
    exit_code = 2
    #: The message, formatted with the error's attributes (``"run folder {path}: {problem}"``).
    template = ""

    def __init__(self, *args, **fields):
        if self.template:
            fields, args = self._template_fields(args, fields), ()
        vars(self).update(fields)
        super().__init__(*args, *fields.values())

    @classmethod
    def _template_fields(cls, args, fields) -> dict:
        """The template's fields, in its order, from their values by position then by name."""
        names = list(dict.fromkeys(name for _, name, _, _ in string.Formatter().parse(cls.template) if name))
        given = dict(zip(names, args))
        if len(args) > len(names) or given.keys() & fields.keys() or given.keys() | fields.keys() != set(names):
            raise TypeError(f"{cls.__name__}() takes each of {', '.join(names)} once, by position or by name "
                            f"(got {len(args)} by position, {', '.join(fields) or 'none'} by name)")
        return {name: given[name] if name in given else fields[name] for name in names}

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


class LammpsError(WorkError, RuntimeError):
    """LAMMPS stopped with an error or without finishing its deck.

    Carries the command, its return code and the last lines of the LAMMPS log followed by the
    launcher's own lines, or of the screen output when there is no log (``log_tail``); ``log``
    is the run folder's log.lammps when it exists, else "".  Its message is one line: the first
    ERROR line (else the last line of output, quoted), and log.lammps only when there is one;
    the tail follows on the next lines (``shearband -v`` shows it).
    """

    def __init__(self, returncode: int | None, log_tail: str, command: list[str] | None = None, folder: str = ""):
        log = Path(folder) / "log.lammps" if folder else None
        super().__init__(returncode=returncode, log_tail=log_tail, command=list(command or []), folder=folder,
                         log=str(log) if log is not None and log.is_file() else "")

    @property
    def launcher(self) -> str:
        """The launcher's part of the command (the words before the LAMMPS executable)."""
        cmd = self.command
        end = cmd.index("-in") - 1 if "-in" in cmd else len(cmd)
        return shlex.join([Path(cmd[0]).name] + cmd[1:end]) if end > 0 else "the launcher"

    def __str__(self) -> str:
        lines = [ln.strip() for ln in self.log_tail.splitlines() if ln.strip()]
        errors = [ln for ln in lines if "ERROR" in ln]
        said = errors[0] if errors else f"last output line {lines[-1]!r}" if lines else "no output"
        if self.log:
            line = f"LAMMPS failed (return code {self.returncode}): {said} (see {self.log})"
        else:
            line = (f"the launcher {self.launcher!r} ended (return code {self.returncode}) before LAMMPS wrote "
                    f"its log: {said}")
        return line + ("\n" + self.log_tail if lines else "")


class LaunchError(SystemFailure):
    """The MPI launcher (or LAMMPS) could not be started at all."""

    def __init__(self, command: list[str], cause: str):
        super().__init__(cause, command=list(command))

    def __str__(self) -> str:
        return f"cannot start {self.command[0] if self.command else 'LAMMPS'}: {self.cause}"


class RankError(LaunchError):
    """The launcher did not start one LAMMPS run of the ranks asked: log.lammps shows other
    processor grids (e.g. two one-rank runs of ``srun -n 2`` without the MPI plugin).
    ``command`` the launcher's words, ``grids`` the (R, S, T) grids the log shows."""

    def __init__(self, command: list[str], asked: int, grids, folder: str = ""):
        super().__init__(command, "processor grids other than the ranks asked")
        self.asked, self.grids, self.folder = asked, [tuple(g) for g in grids], folder

    def __str__(self) -> str:
        seen = ", ".join(f"{r} by {s} by {t}" for r, s, t in self.grids)
        return (f"the launcher {' '.join(self.command)!r} did not start one {self.asked}-rank LAMMPS run: "
                f"{self.folder}/log.lammps shows {len(self.grids)} run(s) with the MPI processor grid {seen} "
                "(with srun, an MPICH needs --mpi=pmi2)")


class RunFolderError(ShearbandError, ValueError):
    """A folder that is not what was asked for: not a finished run (no complete summary.json, a
    missing file), a run of another scene, or one that LAMMPS still writes.  The one such error
    of the project (the comparison refuses unfinished runs with it too); exit code 2."""

    template = "run folder {path}: {problem}"

    def __init__(self, path, problem: str):
        super().__init__(path=str(path), problem=problem)


class InputFileError(ShearbandError, ValueError):
    """A file given as input that cannot be read as what it should be (bad input).

    ``path`` the file, ``problem`` what is wrong; a dump also names the 0-based ``frame`` (None
    when the problem is with the file as a whole) and the LAMMPS ``step`` of that frame when known.
    """

    def __init__(self, path, frame=None, problem: str = "", step=None):
        super().__init__(path=str(path), frame=frame, problem=problem, step=step)

    def __str__(self) -> str:
        where = self.path
        if self.frame is not None:
            where += f", frame {self.frame}"
            if self.step is not None:
                where += f" (step {self.step})"
        return f"{where}: {self.problem}"


class DumpError(InputFileError):
    """A LAMMPS dump that cannot be read: truncated, malformed, cut or damaged, or missing a
    needed column."""

class ProfilesFileError(InputFileError):
    """A file that is not a readable profiles file of :mod:`comparison.measure.store`."""


class NotComputedError(ShearbandError, RuntimeError):
    """A result was read before it was computed."""

    template = "{what} is not computed yet: {how}"
