"""Errors of the comparison package (members of the one family of :mod:`theory.kit.errors`);
:class:`RunFolderError` is dem's (dem owns the run folder), and so are :class:`InputFileError`
and :class:`DumpError` (dem parses the dumps, :mod:`dem.dumps`)."""

from __future__ import annotations

from dem.errors import DumpError, InputFileError, RunFolderError
from theory.kit.errors import ParameterError, ShearbandError

__all__ = ["InputFileError", "DumpError", "RunFolderError", "ProfilesFileError", "NotComputedError", "ParameterError",
           "ShearbandError"]


class ProfilesFileError(InputFileError):
    """A file that is not a readable profiles file of :mod:`comparison.measure.store`."""


class NotComputedError(ShearbandError, RuntimeError):
    """A result was read before it was computed."""

    template = "{what} is not computed yet: {how}"

    def __init__(self, what: str, how: str):
        super().__init__(what=what, how=how)
