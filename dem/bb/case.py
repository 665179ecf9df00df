"""Case BB: plane shear between two bumpy walls at fixed pressure (:class:`dem.case.Case`)."""

from __future__ import annotations

from dem.bb import deck
from dem.bb.policy import PlaneShearPolicy
from dem.bb.summary import plane_shear_summary
from dem.runfolder import DUMPS, TABLES


class PlaneShear:
    name = "BB"
    tables = TABLES
    dumps = DUMPS
    stale_note = deck.STALE_NOTE
    plan = staticmethod(deck.plan)
    plan_in = staticmethod(deck.plan_in)
    resolve_folder = staticmethod(deck.resolve_folder)
    write_deck = staticmethod(deck.write_deck)
    is_current = staticmethod(deck.is_current)
    policy = PlaneShearPolicy
    summarise = staticmethod(plane_shear_summary)
    resumable = staticmethod(deck.resumable)
    resume_gaps = staticmethod(deck.resume_gaps)


CASE = PlaneShear()
