"""The rendered deck: golden text, what a scene leaves out, bad input, wall arrays."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dem.bb.deck import plan, render_deck, write_deck
from dem.bb import walls as W
from dem.contact import collision_time, damping_ratio
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data" / "dem"
SMALL = ROOT / "inputs" / "dem-bb-small.toml"


def _golden(name: str, text: str):
    path = DATA / name
    if os.environ.get("SHEARBAND_UPDATE_GOLDEN"):
        path.write_text(text)
    assert path.exists(), f"golden file {path} missing (set SHEARBAND_UPDATE_GOLDEN=1 to write it)"
    assert text == path.read_text(), f"deck differs from {path}; review and re-bless with SHEARBAND_UPDATE_GOLDEN=1"


def test_golden_deck_small_case():
    _golden("dem-bb-small.in", render_deck(plan(Scene.load(SMALL))))


def test_golden_deck_frictionless():
    s = Scene.from_params("BB", 1.0, H=10, mu=0.0, nu_s=0.636 - 0.01, dem={"wall_area": 100.0, "stresses": False},
                          name="frictionless")
    text = render_deck(plan(s))
    _golden("frictionless.in", text)
    # a frictionless scene has no tangential model with stiffness or friction, no mu
    assert "linear_history" not in text and "mindlin" not in text
    assert "tangential linear_nohistory 0.0 0.0" in text
    assert "variable mu" not in text and "${mu}" not in text
    # a run that does not ask for stresses does not dump forces
    assert "pair/local" not in text.replace("pair/local dist", "") and "contacts.dump" not in text


def test_no_gravity_and_contract_settings():
    text = render_deck(plan(Scene.load(SMALL)))
    assert "gravity" not in text
    for line in ("units           lj", "atom_style      sphere", "dimension       3", "boundary        p f p",
                 "comm_modify     vel yes", "damping coeff_restitution"):
        assert line in text
    assert "production all custom ${n_dump} production.dump id type radius mass x y z vx vy vz" in text
    assert "sort id format float %20.15g" in text
    # every override is an index variable
    index_vars = {ln.split()[1] for ln in text.splitlines() if ln.startswith("variable") and ln.split()[2] == "index"}
    assert {"U", "p", "e", "mu", "kn", "kt_over_kn", "dt_per_tc", "n_flow", "seed", "t_prep", "t_shear", "t_prod"} <= index_vars


def test_time_step_from_collision_time():
    s = Scene.load(SMALL)
    p = plan(s)
    # linear spring-dashpot by hand: t_c = pi / sqrt(k/m_eff - (eta/2 m_eff)^2), m_eff = pi/12,
    # eta = sqrt(4 m_eff k / (1 + (pi/ln e)^2)) (LAMMPS coeff_restitution)
    m_eff, k, e = math.pi / 12, 1.0e4, 0.7
    eta = math.sqrt(4 * m_eff * k / (1 + (math.pi / math.log(e)) ** 2))
    t_c = math.pi / math.sqrt(k / m_eff - (eta / (2 * m_eff)) ** 2)
    assert p.t_c == pytest.approx(t_c, rel=1e-12)
    assert p.dt == pytest.approx(t_c / 50, rel=1e-12)
    assert damping_ratio(1.0) == 0.0
    assert collision_time(1e4, 1.0) == pytest.approx(math.pi * math.sqrt(m_eff / 1e4))


def test_write_deck_lays_out_folder(tmp_path):
    s = Scene.load(SMALL)
    deck = write_deck(s, tmp_path)
    folder = deck.parent
    assert folder.name == f"dem-bb-small-{s.short_hash}"
    assert Scene.load(folder / "scene.toml").hash == s.hash
    data = (folder / "walls.data").read_text().splitlines()
    p = plan(s)
    atoms = [ln.split() for ln in data[data.index("Atoms # sphere") + 2:] if ln.strip()]
    assert len(atoms) == p.n_wall
    assert {a[1] for a in atoms} == {"2", "3"}
    assert p.n_flow == round(10.0 * p.wall_area)
    assert p.wall_area == pytest.approx(100.0, rel=1e-12)


# ----------------------------------------------------------------------------- wall arrays
@pytest.mark.parametrize("layout", [pytest.param("random", marks=pytest.mark.long), "regular"])
def test_realised_wall_density_against_psi(layout):
    psi = math.pi / 4
    n = W.density_from_psi(psi)
    assert n == pytest.approx(0.5)                         # l = (sqrt 2 - 1) d: n = 1/(d + l)^2 = 1/2
    assert W.spacing_from_psi(psi) == pytest.approx(math.sqrt(2) - 1)
    bottom, top = W.build_walls(psi, 200.0, layout, seed=7)
    for wall in (bottom, top):
        assert wall.Lx * wall.Lz == pytest.approx(200.0, rel=1e-12)
        # a whole number of spheres: the density can miss n by at most half a sphere per area,
        # plus what the hexagonal cell's row count costs (< 2 percent here)
        assert abs(wall.density - n) / n < 0.02
        assert abs(wall.psi - psi) < 0.01
        assert wall.min_distance() >= 1.0 - 1e-9           # glued spheres do not overlap
        assert wall.largest_hole() < W.HOLE_MAX            # no flowing sphere reaches the plane


@pytest.mark.long
def test_random_array_is_disordered_and_plain_adsorption_has_holes():
    rng = np.random.default_rng(3)
    L = 20.0
    rsa = W.random_sequential_adsorption(200, L, L, rng)
    # the premise: a plain random array at the density of psi = pi/4 has holes wider than d
    assert W.circumradii(rsa, L, L).max() > 1.0
    bottom, _ = W.build_walls(math.pi / 4, 400.0, "random", seed=11)
    regular, _ = W.build_walls(math.pi / 4, 400.0, "regular", seed=11)
    assert W.hex_order(regular) == pytest.approx(1.0)
    assert W.hex_order(bottom) < 0.9 * W.hex_order(regular)


@pytest.mark.long
def test_walls_depend_on_seed():
    a, _ = W.build_walls(math.pi / 4, 100.0, "random", seed=1)
    b, _ = W.build_walls(math.pi / 4, 100.0, "random", seed=2)
    assert not np.allclose(a.xz, b.xz)


@pytest.mark.parametrize("psi, layout", [(math.pi / 6, "random"), (1.2, "regular"), (1.2, "random")])
def test_bad_bumpiness_is_refused(psi, layout):
    with pytest.raises(ParameterError, match="psi"):
        W.check_bumpiness(psi, layout)


def test_only_bb_runs():
    s = Scene.from_params("BE", 1.0, psi=math.pi / 4)
    with pytest.raises(ParameterError, match="case"):
        plan(s)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "comparison.cli.main", *args], capture_output=True, text=True, cwd=ROOT)


def test_cli_deck_and_bad_input(tmp_path):
    r = _cli("dem", "deck", "--case", "BB", "--U", "1", "--H", "5", "--wall-area", "25", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    deck = Path(r.stdout.strip())
    assert deck.name == "deck.in" and deck.exists()
    for bad, name in ((["--psi", "1.4"], "psi"), (["--stiffness", "-3"], "stiffness"), (["--target-se", "2"], "target_se")):
        r = _cli("dem", "deck", "--case", "BB", "--U", "1", *bad, "--out", str(tmp_path))
        assert r.returncode == 2
        assert name in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    r = _cli("dem", "deck", "--case", "EE", "--U", "1", "--out", str(tmp_path))
    assert r.returncode == 2 and "case" in r.stderr and "Traceback" not in r.stderr


def test_a_written_deck_is_run_with_its_own_walls(tmp_path, monkeypatch):
    """dem.run on a folder where the deck of the scene was written reads the walls back from
    walls.data (no Monte Carlo: the deck is the one run by hand); a walls.data that is not what
    its plan renders (here a sphere missing, so the atom count is wrong) is not taken."""
    import dem.bb.deck as D

    scene = Scene.from_params("BB", 1.0, H=5, dem={"wall_area": 25.0}, name="again")
    deck = write_deck(scene, tmp_path, exact=True)
    want = render_deck(plan(scene)), D.render_walls_data(plan(scene))
    D._PLANS.clear()
    monkeypatch.setattr(D.walls, "random_array", lambda *a, **k: pytest.fail("the walls were built again"))
    p = D.plan_in(scene, deck.parent)
    assert (render_deck(p), D.render_walls_data(p)) == want
    assert p.bottom.layout == p.top.layout == "random"
    # a sphere missing: the walls are built again (here: the test fails them)
    data = (deck.parent / "walls.data").read_text().splitlines()
    (deck.parent / "walls.data").write_text("\n".join(data[:-1]) + "\n")
    with pytest.raises(pytest.fail.Exception, match="built again"):
        D.plan_in(scene, deck.parent)


def test_a_kept_plan_is_of_the_very_scene():
    """Plans are kept by scene hash, which leaves out the name: a scene of the same hash and
    another name gets its own name in the deck's comments, and the same walls."""
    a = Scene.from_params("BB", 1.0, H=5, dem={"wall_area": 25.0}, name="first-name")
    b = Scene.from_params("BB", 1.0, H=5, dem={"wall_area": 25.0}, name="second-name")
    assert a.hash == b.hash
    pa, pb = plan(a), plan(b)
    assert pb.scene == b and "second-name" in render_deck(pb) and "first-name" not in render_deck(pb)
    assert pb.bottom is pa.bottom and pb.top is pa.top


def test_walls_json_holds_the_geometry_of_the_walls_data_beside_it(tmp_path):
    """write_deck measures the arrays once (walls.json: psi by each convention, hole radii) for
    the run's summary; a walls.json that does not describe the folder's walls.data is not used."""
    import json

    from dem.bb.deck import wall_geometry

    scene = Scene.from_mapping({"case": "BB", "U": 1.0, "H": 5.0, "psi": "pi/4", "dem": {"wall_area": 25.0}})
    p = plan(scene)
    folder = write_deck(scene, tmp_path, exact=True).parent
    want = {"bottom": W.realised_psis(p.bottom), "top": W.realised_psis(p.top)}
    assert json.loads(json.dumps(want)) == wall_geometry(folder, p)
    assert want["bottom"]["largest_hole_radius"] == p.bottom.largest_hole() < 1.0
    geo = json.loads((folder / "walls.json").read_text())
    geo["bottom"]["largest_hole_radius"] = 99.0
    (folder / "walls.json").write_text(json.dumps(geo))
    assert wall_geometry(folder, p)["bottom"]["largest_hole_radius"] == 99.0  # read, not measured
    (folder / "walls.data").write_text((folder / "walls.data").read_text() + "\n")  # other walls
    assert wall_geometry(folder, p) == json.loads(json.dumps(want))  # measured again
