"""Errors of the DEM package (members of the one family in :mod:`theory.kit.errors`)."""

from __future__ import annotations

import shlex
from pathlib import Path

from theory.kit.errors import ShearbandError, SystemFailure, WorkError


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
