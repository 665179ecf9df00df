"""Errors of the comparison package (members of the one family of :mod:`theory.errors`);
:class:`RunFolderError` is dem's (dem owns the run folder)."""

from __future__ import annotations

from dem.errors import RunFolderError
from theory.errors import ParameterError, ShearbandError

__all__ = ["InputFileError", "DumpError", "RunFolderError", "ProfilesFileError", "NotComputedError", "ParameterError",
           "ShearbandError"]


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
    """A file that is not a readable profiles file of :mod:`comparison.store`."""


class NotComputedError(ShearbandError, RuntimeError):
    """A result was read before it was computed."""

    template = "{what} is not computed yet: {how}"

    def __init__(self, what: str, how: str):
        super().__init__(what=what, how=how)
