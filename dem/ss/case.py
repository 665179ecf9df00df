"""Case SS: homogeneous simple shear in a periodic box at fixed pressure (:class:`dem.case.Case`)."""

from __future__ import annotations

from dem.ss import deck
from dem.ss.policy import DUMPS, TABLES, SimpleShearPolicy
from dem.ss.summary import summarise


class SimpleShear:
    name = "SS"
    tables = TABLES
    dumps = DUMPS
    stale_note = deck.STALE_NOTE
    plan = staticmethod(deck.plan)
    resolve_folder = staticmethod(deck.resolve_folder)
    write_deck = staticmethod(deck.write_deck)
    is_current = staticmethod(deck.is_current)
    policy = SimpleShearPolicy
    summarise = staticmethod(summarise)
    resumable = staticmethod(deck.resumable)

    @staticmethod
    def plan_in(scene, folder):
        return deck.plan(scene)

    @staticmethod
    def resume_gaps(plan, step: int, phase: str) -> tuple[str, ...]:
        return ()


CASE = SimpleShear()
