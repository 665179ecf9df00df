"""The DEM cases the harness runs: each case's deck, control policy, summary and outputs.

A case is added by writing its deck module (plan, write_deck, resolve_folder, is_current), its
policy (the interface of :class:`dem.control.ControlPolicy`) and its summary function (that of
:func:`dem.summary.plane_shear_summary`) in modules of its own and naming them here;
:func:`dem.runner.run` and the others are not touched.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from theory.errors import ParameterError

from . import deck
from .control import PlaneShearPolicy
from .runfolder import DUMPS, TABLES
from .summary import plane_shear_summary


@dataclass(frozen=True)
class Case:
    #: plan(scene), write_deck(scene, out, exact, plan_), resolve_folder(scene, out, exact),
    #: is_current(folder, plan), STALE_NOTE
    deck: ModuleType
    policy: type
    summarise: Callable
    #: The plan of a scene for a folder that may already hold its deck (BB: its walls read back).
    plan_in: Callable
    #: What LAMMPS writes in the run folder: tables (rows appended) and dumps (frames appended).
    tables: tuple[str, ...]
    dumps: tuple[str, ...]
    #: resumable(plan, step, phase, carry): whether a run resumed from the restart file at `step`
    #: (of a segment of `phase`, with the state its index line carries) follows the uninterrupted
    #: run's trajectory to the last digit.
    resumable: Callable = lambda plan, step, phase, carry=None: True
    #: resume_gaps(plan, step, phase): the tables that lose a block across that restart.
    resume_gaps: Callable = lambda plan, step, phase: ()


def _bb() -> Case:
    return Case(deck, PlaneShearPolicy, plane_shear_summary, deck.plan_in, TABLES, DUMPS, deck.resumable,
                deck.resume_gaps)


def _ss() -> Case:
    from . import ss_deck, ss_run  # only when an SS scene runs

    return Case(ss_deck, ss_run.SimpleShearPolicy, ss_run.summarise, lambda scene, folder: ss_deck.plan(scene),
                ss_run.TABLES, ss_run.DUMPS, ss_deck.resumable)


#: The cases, each named by a function that returns its Case (its modules imported when it runs).
CASES = {"BB": _bb, "SS": _ss}


def case_of(scene) -> Case:
    make = CASES.get(scene.case)
    if make is None:
        raise ParameterError("case", scene.case, f"has no DEM harness (cases: {', '.join(sorted(CASES))})")
    return make()
