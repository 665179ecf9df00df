"""Wall options of a scene's [dem] table: mu_wall, the square layout, psi conventions, the
wall length; bad values are one-line errors (exit 2)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from dem.bb.deck import plan, render_deck
from dem.bb import walls as W
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

from helpers import parameter_error

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "inputs" / "validate-bb-small.toml"
MU_WALL_LINE = "pair_coeff      1 2*3 hooke ${kn} ${e} damping coeff_restitution &"


def _scene(mu=0.5, **dem):
    extra = {} if mu else {"nu_s": 0.636}
    return Scene.from_params("BB", 1.0, H=10, mu=mu, dem={"wall_area": 36.0, **dem}, **extra)


def _coeff_lines(text):
    lines = text.splitlines()
    return [ln + " " + lines[i + 1].strip() for i, ln in enumerate(lines) if ln.startswith("pair_coeff")]


def test_mu_wall_only_where_the_scene_has_it():
    plain = render_deck(plan(_scene()))
    assert "mu_wall" not in plain and MU_WALL_LINE not in plain
    text = render_deck(plan(_scene(mu_wall=0.2)))
    coeffs = _coeff_lines(text)
    # the flow-wall pairs come after `pair_coeff * *` (LAMMPS: the later line wins)
    assert coeffs[0].startswith("pair_coeff      * * hooke") and "${mu}" in coeffs[0]
    assert coeffs[1].startswith("pair_coeff      1 2*3 hooke") and coeffs[1].endswith("linear_history ${kt} 0.0 ${mu_wall}")
    assert "variable mu_wall" in text and "index 0.2" in text.split("variable mu_wall")[1].splitlines()[0]


def test_frictionless_walls_have_no_tangential_model():
    text = render_deck(plan(_scene(mu_wall=0.0)))
    assert _coeff_lines(text)[1].endswith("tangential linear_nohistory 0.0 0.0")
    # frictionless flow with frictional walls: kt and spins come in, mu does not
    text = render_deck(plan(_scene(mu=0.0, mu_wall=0.5)))
    assert "${mu}" not in text and "variable kt " in text and "omegax omegay omegaz" in text
    # a frictionless scene: no tangential model, no stiffness kt, no spins in the dump
    text = render_deck(plan(_scene(mu=0.0)))
    assert "linear_history" not in text and "kt" not in text and "omega" not in text
    assert "omegax omegay omegaz" in render_deck(plan(_scene()))


def test_new_keys_keep_the_identity_of_older_scenes():
    s = Scene.load(SMALL)
    assert "mu_wall" not in s.physics()["dem"]
    assert _scene(mu_wall=0.5).hash != _scene().hash
    assert Scene.load(SMALL).to_toml().count("mu_wall") == 0


@pytest.mark.parametrize("dem, name", [({"mu_wall": -0.1}, "mu_wall"),
                                       ({"wall_layout": "regular", "psi_convention": "area"}, "psi_convention"),
                                       ({"psi_convention": "spacing"}, "psi_convention"),   # random: density only
                                       ({"wall_layout": "hexagon"}, "wall_layout"),
                                       ({"wall_length": -3.0}, "wall_length")])
def test_bad_values_are_parameter_errors(dem, name):
    err = parameter_error(_scene, **dem)
    assert err.name == name
    assert "\n" not in str(err)


@pytest.mark.parametrize("flag, value", [("mu_wall", "-0.1"), ("psi_convention", "area")])
def test_bad_values_exit_2_in_one_line(tmp_path, flag, value):
    text = SMALL.read_text()
    if flag == "psi_convention":
        text = text.replace('wall_layout = "random"', 'wall_layout = "regular"')
        text += f'psi_convention = "{value}"\n'
    else:
        text += f"{flag} = {value}\n"
    f = tmp_path / "bad.toml"
    f.write_text(text)
    r = subprocess.run([sys.executable, "-m", "comparison.cli.main", "dem", "deck", str(f), "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0], r.stderr


@pytest.mark.parametrize("layout, convention, psi, a", [
    ("regular", "spacing", math.pi / 6, 1.0),                       # touching hexagonal array
    ("regular", "resting", math.pi / 4, math.sqrt(3) / math.sqrt(2)),  # 1.225 d
    ("square", "resting", math.pi / 4, 1.0),                        # touching square array
    ("regular", "resting", math.pi / 3, 1.5),
])
def test_conventions_realise_psi(layout, convention, psi, a):
    bottom, top = W.build_walls(psi, 64.0, layout, seed=3, convention=convention)
    got = W.realised_psis(bottom)
    assert got["nearest_neighbour"] == pytest.approx(a, rel=1e-9)
    assert got[convention] == pytest.approx(psi, rel=1e-9)
    assert top.n == bottom.n and bottom.largest_hole() < W.HOLE_MAX


def test_impossible_conventions_are_refused():
    with pytest.raises(ParameterError, match="overlap"):
        W.build_walls(math.pi / 6, 64.0, "regular", seed=3, convention="resting")   # spacing 0.87 d
    with pytest.raises(ParameterError, match="through"):
        W.build_walls(math.pi / 4, 64.0, "square", seed=3)    # holes of radius d by density


def test_wall_length_sets_the_flow_direction():
    # whole rows of a hexagonal array: at least the length asked for, within two lattice steps
    # (1.52 d at psi = pi/4 by density), on exactly the wall area, with the density within 5 %
    step = math.sqrt(2.0 / (math.sqrt(3.0) * W.density_from_psi(math.pi / 4)))
    for layout, area, length in (("random", 100.0, 12.0), ("regular", 64.0, 12.0), ("regular", 100.0, 10.0)):
        bottom, _ = W.build_walls(math.pi / 4, area, layout, seed=5, length=length)
        # (100 d^2: 48-52 spheres in whole even rows give 9.3 or 12.4 d, nothing between)
        assert length <= bottom.Lx < length + 2 * step and bottom.Lx * bottom.Lz == pytest.approx(area, rel=1e-12)
        assert abs(bottom.density - 0.5) <= 0.05 * 0.5 and bottom.largest_hole() < W.HOLE_MAX
    square, _ = W.build_walls(math.pi / 4, 100.0, "square", seed=5, convention="resting", length=12.0)
    assert square.Lx == pytest.approx(12.0)
