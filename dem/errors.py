"""Errors of the DEM package (members of the one family in :mod:`theory.errors`)."""

from __future__ import annotations

from theory.errors import ShearbandError


class LammpsError(ShearbandError, RuntimeError):
    """LAMMPS stopped with an error or without finishing its deck.

    Carries the command, its return code and the last lines of the LAMMPS log (or screen
    output), and builds its one-line-first message in ``__str__``.
    """

    def __init__(self, returncode: int | None, log_tail: str, command: list[str] | None = None, folder: str = ""):
        self.returncode = returncode
        self.log_tail = log_tail
        self.command = list(command or [])
        self.folder = folder
        super().__init__(returncode, log_tail)

    def __str__(self) -> str:
        where = f" in {self.folder}" if self.folder else ""
        errors = [ln for ln in self.log_tail.splitlines() if "ERROR" in ln]
        first = errors[0].strip() if errors else "no ERROR line in the log"
        return f"LAMMPS failed{where} (return code {self.returncode}): {first}\n--- log tail ---\n{self.log_tail}"


class RunFolderError(ShearbandError, RuntimeError):
    """A run folder is incomplete, damaged, or belongs to another scene."""

    def __init__(self, folder: str, reason: str):
        self.folder = folder
        self.reason = reason
        super().__init__(folder, reason)

    def __str__(self) -> str:
        return f"run folder {self.folder}: {self.reason}"
