"""Case SS: homogeneous simple shear in a periodic box at fixed pressure (:class:`dem.case.Case`)."""

from __future__ import annotations

from dem.case import DeckCase
from dem.ss import deck
from dem.ss.policy import DUMPS, TABLES, SimpleShearPolicy
from dem.ss.summary import summarise

CASE = DeckCase("SS", deck, tables=TABLES, dumps=DUMPS, policy=SimpleShearPolicy, summarise=summarise)
