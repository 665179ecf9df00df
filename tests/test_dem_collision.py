"""Binary collisions with the contact model of the real deck: restitution equals e.

The contact lines (pair style, coefficients, neighbour settings, time step) and the wall fixes
(bottom frozen, top rigid and free in y) are taken from the deck rendered for a scene, so what is
measured is what the runs use.  Head-on collisions: flow-flow, flow-bottom wall (frozen, infinite
mass) and flow-top wall (a rigid body of two spheres, free in y).  The restitution is the ratio of
the normal relative velocities after and before (reference: the definition of e).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from dem.bb.deck import plan, render_deck
from dem.process import find_executable
from helpers import deck_parts
from theory.kit.scene import Scene

pytestmark = pytest.mark.dem


def _collide(scene: Scene, tmp_path: Path, v: float) -> dict:
    params, contact, fixes = deck_parts(render_deck(plan(scene)))
    deck = "\n".join([
        *params,
        "units lj", "atom_style sphere", "atom_modify map array", "dimension 3", "boundary p f p",
        "comm_modify vel yes", "newton off",
        "region box block 0 10 -3 10 0 10 units box", "create_box 3 box",
        "create_atoms 2 single 5.0 0.0 5.0 units box",   # 1: bottom wall sphere
        "create_atoms 3 single 5.0 6.0 5.0 units box",   # 2, 3: the top wall (mass 2 m)
        "create_atoms 3 single 2.0 6.0 2.0 units box",
        "create_atoms 1 single 5.0 1.5 5.0 units box",   # 4: towards the bottom wall
        "create_atoms 1 single 8.5 2.0 8.5 units box",   # 5, 6: towards each other
        "create_atoms 1 single 8.5 4.0 8.5 units box",
        "create_atoms 1 single 5.0 4.5 5.0 units box",   # 7: towards the top wall
        "set type * diameter 1.0", "set type * density 1.0",
        "group flow type 1", "group bottom type 2", "group top type 3",
        "velocity flow set 0.0 0.0 0.0 units box",
        f"set atom 4 vy {-v}", f"set atom 5 vy {v}", f"set atom 6 vy {-v}", f"set atom 7 vy {v}",
        *contact, *fixes,
        "thermo 1000",
        "run $(round(3.0/v_dt))",
        'print "DT $(dt:%.17g)"',
        'print "RESULT $(vy[4]:%.15g) $(vy[5]:%.15g) $(vy[6]:%.15g) $(vy[7]:%.15g) $(vy[2]:%.15g) $(vy[3]:%.15g) $(y[4]:%.6g)"',
    ]) + "\n"
    (tmp_path / "collide.in").write_text(deck)
    r = subprocess.run([find_executable("lmp"), "-in", "collide.in", "-log", "none", "-var", "p", "0.0"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:]
    # the deck derives the time step itself: it must be the one the harness plans with
    assert float(re.search(r"^DT (\S+)$", r.stdout, re.M).group(1)) == pytest.approx(plan(scene).dt, rel=1e-12)
    vals = [float(x) for x in re.search(r"^RESULT (.*)$", r.stdout, re.M).group(1).split()]
    v4, v5, v6, v7, vw2, vw3, y4 = vals
    assert y4 > 0.9, "sphere 4 went through the bottom wall sphere"
    assert vw2 == pytest.approx(vw3), "the top wall is not rigid"
    return {
        "flow-bottom": v4 / v,                         # wall at rest, infinite mass
        "flow-flow": (v6 - v5) / (v - (-v)),
        "flow-top": (vw2 - v7) / v,                    # the top wall recoils (mass 2 m)
        "top_momentum": (2 * vw2 + v7) / v,            # momentum balance: m v = m v7' + 2 m vw'
    }


@pytest.mark.parametrize("mu, e", [(0.5, 0.7), (0.0, 0.9)])
def test_restitution_is_e(tmp_path, mu, e):
    scene = Scene.from_params("BB", 1.0, H=5, e=e, mu=mu, epsilon=0.53 if e == 0.7 else e, nu_s=0.587,
                              dem={"wall_area": 25.0})
    res = _collide(scene, tmp_path, v=0.5)
    for kind in ("flow-flow", "flow-bottom", "flow-top"):
        assert res[kind] == pytest.approx(e, rel=0.01), (kind, res)
    assert res["top_momentum"] == pytest.approx(1.0, rel=1e-6)
