"""Case BB: plane shear between two bumpy walls at fixed pressure (:class:`dem.case.Case`)."""

from __future__ import annotations

from dem.bb import deck
from dem.bb.policy import PlaneShearPolicy
from dem.bb.summary import plane_shear_summary
from dem.case import DeckCase
from dem.runfolder import DUMPS, TABLES

CASE = DeckCase("BB", deck, tables=TABLES, dumps=DUMPS, policy=PlaneShearPolicy, summarise=plane_shear_summary)
