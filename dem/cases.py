"""The DEM cases the harness runs: each case's control policy and summary.

A case is added by writing its policy (the interface of :class:`dem.control.ControlPolicy`) and
its summary function (that of :func:`dem.summary.plane_shear_summary`) in modules of its own and
naming them here; the others are not touched.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from theory.errors import ParameterError

from .control import PlaneShearPolicy
from .summary import plane_shear_summary


@dataclass(frozen=True)
class Case:
    policy: type
    summarise: Callable


CASES = {"BB": Case(PlaneShearPolicy, plane_shear_summary)}


def case_of(scene) -> Case:
    try:
        return CASES[scene.case]
    except KeyError:
        raise ParameterError("case", scene.case, f"has no DEM harness (cases: {', '.join(sorted(CASES))})") from None
