"""The DEM cases the harness runs, by the scene's ``case``: each a :class:`dem.case.Case` in a
folder of its own (dem/bb, dem/ss); and :func:`run`, the engine run of a scene's case.

A case is added by writing its folder (deck, policy, summary and the Case object) and naming it
in ``CASES``; the engine (:func:`dem.runner.run`) is not touched.
"""

from __future__ import annotations

from pathlib import Path

from dem import runner
from dem.bb.case import CASE as PLANE_SHEAR
from dem.case import Case
from dem.runfolder import RunFolder
from dem.ss.case import CASE as SIMPLE_SHEAR
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

#: The cases, by the scene's ``case``.
CASES: dict[str, Case] = {"BB": PLANE_SHEAR, "SS": SIMPLE_SHEAR}


def case_of(scene: Scene) -> Case:
    """The Case of a scene, or a ParameterError naming the cases there are."""
    case = CASES.get(scene.case)
    if case is None:
        raise ParameterError("case", scene.case, f"has no DEM harness (cases: {', '.join(sorted(CASES))})")
    return case


def run(scene: Scene, out_dir, np: int = 2, **kwargs) -> dict:
    """Run (or resume, or read back) the DEM of a scene (:func:`dem.runner.run` with its case)."""
    return runner.run(case_of(scene), scene, out_dir, np=np, **kwargs)


def resummarise(folder) -> dict:
    """Write a finished run folder's summary.json again by its case's summary
    (:func:`dem.runner.resummarise`); a folder that holds no finished run is a RunFolderError
    (:meth:`RunFolder.open`)."""
    rf = RunFolder.open(folder)
    return runner.resummarise(case_of(rf.scene), rf)


def plan(scene: Scene):
    """Every number of the scene's deck, by its case."""
    return case_of(scene).plan(scene)


def write_deck(scene: Scene, out_dir, exact: bool = False) -> Path:
    """Write the scene's deck into its run folder under ``out_dir``, by its case; return deck.in's path."""
    return case_of(scene).write_deck(scene, out_dir, exact=exact)
