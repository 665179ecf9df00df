"""Helpers that several test modules share (tests import this module, never one another).

``tiny``: the tiny BB scene of the DEM run tests.  ``tiny_toml``: a tiny BB scene file of the
validate and sweep tests (16 d^2 walls, at most 10 time units).  ``deck_parts``: the parameter,
contact and wall-fix lines of a rendered deck, for the tests that build small decks from the
real one.
"""

from __future__ import annotations

import re

from theory.kit.scene import Scene

TINY = dict(case="BB", U=1.0, H=5.0, psi="pi/4", dem={"wall_area": 25.0, "max_time": 30.0, "target_se": 0.02})


def tiny(name="tiny", **dem_changes) -> Scene:
    d = dict(TINY)
    d["dem"] = {**TINY["dem"], **dem_changes}
    return Scene.from_mapping({**d, "name": name})


def tiny_toml(name: str, U: float = 1.0) -> str:
    return f"""name = "{name}"
case = "BB"
U = {U}
H = 5.0
psi = "pi/4"

[dem]
wall_area = 16.0
max_time = 10.0
target_se = 0.05
"""


def deck_parts(text: str) -> tuple[list[str], list[str], list[str]]:
    lines = text.splitlines()
    units = next(i for i, ln in enumerate(lines) if ln.startswith("units"))
    params = [ln for ln in lines[:units] if ln.startswith("variable")]  # index and derived
    start = next(i for i, ln in enumerate(lines) if ln.startswith("pair_style"))
    stop = next(i for i, ln in enumerate(lines) if ln.startswith("timestep"))
    contact = lines[start:stop + 1]
    # each wall fix once, as the walls section defines it (the deck makes the top wall again
    # before each segment of shear and production)
    fixes = list(dict.fromkeys(ln for ln in lines if re.match(r"fix\s+(integrate|bottom_wall|top_load|top_wall)\s", ln)))
    load = [ln for ln in lines if ln.startswith("variable load")]
    return params, contact, load + fixes
