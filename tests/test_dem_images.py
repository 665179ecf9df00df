"""The moving top wall survives any number of crossings of the periodic x boundary.

LAMMPS keeps image flags in 10 bits (-512 .. 511); fix rigid unwraps its body with them, so a
rigid wall that crosses the boundary 512 times falls apart ("Lost atoms").  A tiny-scene run at
U = 1 (Lx = 4.65) died that way at t = 2388, its 512th crossing.  The deck resets the top wall's
x image flags before every segment.  Here the wall fixes and the lines the deck runs before
each segment are taken from the deck rendered for a scene, and a two-sphere top wall is driven across a narrow cell 700 times:
without the reset LAMMPS loses atoms (the failure is real), with it the wall keeps its shape.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from dem.bb.deck import plan, render_deck
from dem.process import find_executable
from helpers import deck_parts  # tests/ is on the path (pytest prepends it)
from theory.kit.scene import Scene

pytestmark = pytest.mark.dem

LX, U, CROSSINGS, SEGMENTS = 1.2, 50.0, 700, 35


def _deck(reset: bool) -> str:
    text = render_deck(plan(Scene.from_params("BB", 1.0, H=5, dem={"wall_area": 25.0})))
    lines = text.splitlines()
    params, contact, fixes = deck_parts(text)
    fixes = [ln for ln in fixes if re.match(r"fix\s+(bottom_wall|top_wall)\s", ln)]
    assert len(fixes) == 2, fixes
    # what the deck does before each segment of shear and of production
    before = []
    for label in ("label           shear_loop", "label           prod_loop"):
        i = lines.index(label)
        j = next(k for k in range(i, len(lines)) if lines[k].startswith("run "))
        before.append(lines[i + 1:j])
    assert before[0] == before[1] and any(" image " in ln for ln in before[0]), before
    resets = before[0]
    return "\n".join([
        *params,
        "units lj", "atom_style sphere", "atom_modify map array", "dimension 3", "boundary p f p",
        "comm_modify vel yes", "newton off",
        f"region box block 0 {LX} -3 10 0 2 units box", "create_box 3 box",
        "create_atoms 2 single 0.6 0.0 1.0 units box",   # the bottom wall, far below
        "create_atoms 3 single 0.3 5.0 0.5 units box",   # the top wall: two spheres
        "create_atoms 3 single 0.9 5.0 1.5 units box",
        "set type * diameter 1.0", "set type * density 1.0",
        "group bottom type 2", "group top type 3",
        *contact,
        *fixes,
        "unfix top_wall",
        f"velocity top set {U} 0.0 0.0 units box",
        next(ln for ln in fixes if ln.startswith("fix             top_wall")),
        "thermo 100000",
        f"variable n_run equal round({CROSSINGS * LX / U / SEGMENTS}/v_dt)",
        "label loop", "variable k loop " + str(SEGMENTS),
        *(resets if reset else []),
        "run ${n_run} post no",
        "next k", "jump SELF loop",
        'print "RESULT $(count(top)) $(x[2]:%.15g) $(x[3]:%.15g) $(vx[2]:%.15g) $(y[2]:%.15g) $(y[3]:%.15g)"',
    ]) + "\n"


def _run(tmp_path: Path, reset: bool) -> subprocess.CompletedProcess:
    (tmp_path / "wall.in").write_text(_deck(reset))
    return subprocess.run([find_executable("lmp"), "-in", "wall.in", "-log", "none", "-var", "p", "0.0"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)


def test_without_the_reset_the_wall_falls_apart(tmp_path):
    r = _run(tmp_path, reset=False)
    assert r.returncode != 0 and "Lost atoms" in r.stdout + r.stderr, r.stdout[-2000:]


def test_with_the_reset_the_wall_crosses_700_times_intact(tmp_path):
    r = _run(tmp_path, reset=True)
    assert r.returncode == 0, r.stdout[-2000:]
    n, x2, x3, vx, y2, y3 = (float(v) for v in re.search(r"^RESULT (.*)$", r.stdout, re.M).group(1).split())
    assert n == 2 and vx == pytest.approx(U, rel=1e-12)
    assert y2 == pytest.approx(5.0, abs=1e-12) and y3 == pytest.approx(5.0, abs=1e-12)
    # the spheres keep their spacing in x (modulo the periodic cell)
    assert ((x3 - x2) % LX) == pytest.approx(0.6, abs=1e-9)


@pytest.mark.slow
def test_a_harness_run_past_the_512th_crossing(tmp_path):
    """The real thing, through the harness: the tiny scene (Lx = 4.65) at U = 1 for 2450 time
    units of production, which died at t = 2388 before the reset.  230 s on 2 cores."""
    from dem import run

    scene = Scene.from_mapping({"name": "crossings", "case": "BB", "U": 1.0, "H": 5.0, "psi": "pi/4",
                                "dem": {"wall_area": 25.0, "max_time": 2450.0, "target_se": 1e-6}})
    s = run(scene, tmp_path, np=2, progress=False)
    t_end = s["t_steady"] + s["t_production"]
    assert s["complete"] and s["stop_reason"] == "max_time"
    assert (t_end - s["t_shear_begin"]) * scene.U / s["Lx"] > 520
    assert s["regime"]["escaped_none"] and s["regime"]["wall_in_contact"]
