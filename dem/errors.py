"""Errors of the DEM package (members of the one family in :mod:`theory.errors`)."""

from __future__ import annotations

from theory.errors import ShearbandError, WorkError


class LammpsError(WorkError, RuntimeError):
    """LAMMPS stopped with an error or without finishing its deck.

    Carries the command, its return code and the last lines of the LAMMPS log (or screen
    output, ``log_tail``); its message is one line: the first ERROR line and where the log is.
    """

    def __init__(self, returncode: int | None, log_tail: str, command: list[str] | None = None, folder: str = ""):
        self.returncode = returncode
        self.log_tail = log_tail
        self.command = list(command or [])
        self.folder = folder
        super().__init__(returncode, log_tail)

    def __str__(self) -> str:
        errors = [ln for ln in self.log_tail.splitlines() if "ERROR" in ln]
        first = errors[0].strip() if errors else "no ERROR line in the log"
        where = f" (see {self.folder}/log.lammps)" if self.folder else ""
        return f"LAMMPS failed (return code {self.returncode}): {first}{where}"


class LaunchError(WorkError, OSError):
    """The MPI launcher (or LAMMPS) could not be started at all."""

    def __init__(self, command: list[str], cause: str):
        self.command = list(command)
        self.cause = cause
        super().__init__(None, cause)

    def __str__(self) -> str:
        return f"cannot start {self.command[0] if self.command else 'LAMMPS'}: {self.cause}"


class RunFolderError(ShearbandError, ValueError):
    """A folder that is not what was asked for: not a finished run (no complete summary.json, a
    missing file), a run of another scene, or one that LAMMPS still writes.  The one such error
    of the project (the comparison refuses unfinished runs with it too); exit code 2."""

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(self.path, problem)

    def __str__(self) -> str:
        return f"run folder {self.path}: {self.problem}"
