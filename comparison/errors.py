"""Errors of the comparison package (members of the one family of :mod:`theory.errors`);
:class:`RunFolderError` is dem's (dem owns the run folder)."""

from __future__ import annotations

from dem.errors import RunFolderError
from theory.errors import ParameterError, ShearbandError

__all__ = ["DumpError", "RunFolderError", "NotComputedError", "ParameterError", "ShearbandError"]


class DumpError(ShearbandError, ValueError):
    """A LAMMPS dump that cannot be read: truncated, malformed, or missing a needed column.

    ``frame`` is the 0-based frame index (None when the problem is with the file as a whole),
    ``step`` the LAMMPS timestep of that frame when known.
    """

    def __init__(self, path, frame=None, problem: str = "", step=None):
        self.path = str(path)
        self.frame = frame
        self.step = step
        self.problem = problem
        super().__init__(self.path, frame, problem, step)

    def __str__(self) -> str:
        where = self.path
        if self.frame is not None:
            where += f", frame {self.frame}"
            if self.step is not None:
                where += f" (step {self.step})"
        return f"{where}: {self.problem}"


class NotComputedError(ShearbandError, RuntimeError):
    """A result was read before it was computed."""

    def __init__(self, what: str, how: str):
        self.what = what
        self.how = how
        super().__init__(what, how)

    def __str__(self) -> str:
        return f"{self.what} is not computed yet: {self.how}"
