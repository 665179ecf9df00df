"""What the DEM engine needs of a case: the :class:`Case` protocol.

:func:`dem.runner.run` receives a Case and never imports one; the cases live in folders of
their own (dem/bb: plane shear between bumpy walls; dem/ss: homogeneous simple shear), each
with its deck, control policy and summary, and dem/cases.py names them.  A new case is a new
folder with an object of this shape, and one line in dem/cases.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

from theory.kit.scene import Scene


class Case(Protocol):
    #: The scene's ``case`` this object runs ("BB", "SS").
    name: str
    #: What LAMMPS writes in the run folder: tables (rows appended) and dumps (frames appended).
    tables: tuple[str, ...]
    dumps: tuple[str, ...]
    #: What a finished run whose deck is not the one this code writes is told.
    stale_note: str

    def plan(self, scene: Scene):
        """Every number of the scene's deck."""

    def plan_in(self, scene: Scene, folder: Path):
        """The plan of a scene for a folder that may already hold its deck (BB: its walls read back)."""

    def resolve_folder(self, scene: Scene, out_dir, exact: bool = False) -> Path:
        """The run folder of the scene under ``out_dir`` (``exact``: out_dir itself)."""

    def write_deck(self, scene: Scene, out_dir, exact: bool = False, plan_=None) -> Path:
        """Write deck.in (and what it reads) into the run folder; return deck.in's path."""

    def is_current(self, folder: Path, plan) -> bool:
        """Whether the folder's deck is exactly the one this code writes for ``plan``."""

    def policy(self, scene: Scene, plan, folder: Path | None = None):
        """The control policy (:class:`dem.control.ControlPolicy`) of a run."""

    def summarise(self, folder: Path, scene: Scene, plan, state: dict) -> dict:
        """summary.json of a finished run."""

    def resumable(self, plan, step: int, phase: str, carry: dict | None = None) -> bool:
        """Whether a run resumed from the restart file at ``step`` (of a segment of ``phase``,
        with the state ``carry`` its index line holds) follows the uninterrupted run's
        trajectory to the last digit."""

    def resume_gaps(self, plan, step: int, phase: str) -> tuple[str, ...]:
        """The tables that lose a block across a resume from that restart."""


class DeckCase:
    """A :class:`Case` whose deck-side functions are those of its deck module (``plan``,
    ``plan_in``, ``resolve_folder``, ``write_deck``, ``is_current``, ``resumable``,
    ``resume_gaps`` and its ``STALE_NOTE``), with its name, the files LAMMPS writes, its control
    policy and its summary."""

    def __init__(self, name: str, deck, *, tables: tuple[str, ...], dumps: tuple[str, ...], policy, summarise):
        self.name, self.tables, self.dumps = name, tables, dumps
        self.policy, self.summarise = policy, summarise
        self.stale_note = deck.STALE_NOTE
        self.plan, self.plan_in = deck.plan, deck.plan_in
        self.resolve_folder, self.write_deck, self.is_current = deck.resolve_folder, deck.write_deck, deck.is_current
        self.resumable, self.resume_gaps = deck.resumable, deck.resume_gaps
