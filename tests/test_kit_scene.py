"""Scenes (TOML, validation, identity) and the command-line contract of DESIGN.md."""

import json
import math
from pathlib import Path

import pytest

from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------- scenes
def test_every_shipped_scene_loads_and_round_trips(tmp_path):
    files = sorted((ROOT / "inputs").glob("*.toml"))
    assert len(files) >= 7
    for f in files:
        scene = Scene.load(f)
        again = tmp_path / f.name
        again.write_text(scene.to_toml())
        assert Scene.load(again) == scene
        assert Scene.load(again).hash == scene.hash


def test_scene_carries_only_what_its_case_needs(tmp_path):
    ee = Scene.from_params("EE", 1.0)
    assert ee.psi is None and ee.H is None
    be = Scene.from_params("BE", 1.0)
    assert be.psi == pytest.approx(math.pi / 4) and be.H is None
    bb = Scene.from_params("BB", 1.0)
    assert bb.H == 10.0
    f = tmp_path / "bad.toml"
    f.write_text('case = "EE"\nU = 1.0\npsi = 0.5\n')
    with pytest.raises(ParameterError, match="psi: not used by case EE"):
        Scene.load(f)
    f.write_text('case = "BB"\nU = 1.0\nmoo = 3\n')
    with pytest.raises(ParameterError, match="moo: unknown parameter"):
        Scene.load(f)
    f.write_text('case = "BB"\nU = 1.0\n[dem]\nwall_aera = 3.0\n')
    with pytest.raises(ParameterError, match="wall_aera: unknown DEM setting"):
        Scene.load(f)


def test_friction_table_and_angles():
    s = Scene.from_params("BE", 1.0, mu=0.1, psi="pi/6")
    assert (s.epsilon, s.nu_s) == (0.59, 0.613)
    assert s.psi == pytest.approx(math.pi / 6)
    assert Scene.from_params("BB", 1.0, psi="3*pi/8").psi == pytest.approx(3 * math.pi / 8)
    assert Scene.from_params("BB", 1.0, mu=0.0, nu_s=0.63).epsilon == 0.7  # frictionless: epsilon = e
    with pytest.raises(ParameterError, match="epsilon: must be given with mu = 0.3"):
        Scene.from_params("BB", 1.0, mu=0.3)
    with pytest.raises(ParameterError, match="psi"):
        Scene.from_params("BB", 1.0, psi="pie/4")


def test_hash_names_the_physics_not_the_name():
    a = Scene.from_params("BB", 1.0, name="one")
    b = Scene.from_params("BB", 1.0, name="two")
    c = Scene.from_params("BB", 1.1)
    assert a.hash == b.hash != c.hash
    assert len(a.short_hash) == 12
    assert 1 <= a.seed < 2**31


# ---------------------------------------------------------------------- command line
def test_solve_json_contract(shearband_json):
    d = shearband_json("solve", "--case", "BB", "--U", "1", "--json")
    for key in ("case", "U", "stress_ratio", "thickness", "status", "message"):
        assert key in d
    assert d["status"] == "converged" and d["case"] == "BB" and d["U"] == 1.0
    assert (d["H"], d["e"], d["epsilon"], d["nu_s"]) == (10.0, 0.7, 0.53, 0.587)
    assert d["psi"] == pytest.approx(math.pi / 4)


def test_solve_from_a_scene_file_with_a_flag_override(shearband):
    r = shearband("solve", str(ROOT / "inputs" / "paper-bb-h5.toml"), "--U", "2", "--json")
    d = json.loads(r.stdout)
    assert r.returncode == 0 and d["H"] == 5.0 and d["U"] == 2.0


def test_failed_solve_exits_nonzero_with_its_status(shearband):
    r = shearband("solve", "--case", "BE", "--U", "0.05", "--json")
    d = json.loads(r.stdout)
    assert r.returncode == 1
    assert d["status"] == "no_solution" and d["stress_ratio"] is None


def test_a_solve_without_solution_says_so_in_one_line_on_stderr(capsys):
    from comparison.cli.main import main

    assert main(["solve", "--case", "BE", "--U", "0.05"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1
    assert err.startswith("shearband solve: error: no_solution: case BE at U = 0.05: No BE band for U <= U_min")


def test_a_solve_that_does_not_converge_prints_its_json_and_one_line_on_stderr(monkeypatch, capsys):
    from comparison.cli.main import main
    from theory import solver
    from theory.solution import TERMINATION_MESSAGES, Solution

    def stuck(case, U, **kw):
        return Solution(case=case, U=U, params={}, status="max_iterations",
                        message=TERMINATION_MESSAGES["max_iterations"])

    monkeypatch.setattr(solver, "solve", stuck)
    assert main(["solve", "--case", "BB", "--U", "1", "--json"]) == 1
    out, err = capsys.readouterr()
    assert json.loads(out)["status"] == "max_iterations"
    assert err == ("shearband solve: error: max_iterations: case BB at U = 1: The maximum number of Newton "
                   "iterations was reached without convergence.\n")


@pytest.mark.parametrize("args,name", [
    (["--case", "BB", "--U", "1", "--nu-s", "0.7"], "nu_s"),
    (["--case", "BB", "--U", "1", "--e", "0"], "e"),
    (["--case", "BB", "--U", "1", "--epsilon", "1.2"], "epsilon"),
    (["--case", "BB", "--U", "1", "--psi", "2"], "psi"),
    (["--case", "BB", "--U", "1", "--H", "0"], "H"),
    (["--case", "BB", "--U", "-1"], "U"),
    (["--case", "XX", "--U", "1"], "case"),
    (["--case", "EE", "--U", "1", "--H", "4"], "H"),
    (["--case", "BB"], "U"),
    (["does-not-exist.toml"], "scene"),
])
def test_bad_input_is_one_line_exit_2(args, name, shearband):
    r = shearband("solve", *args, "--json")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert f"{name}:" in lines[0]
    assert r.stdout == ""


def test_sweep_command(shearband_json):
    rows = shearband_json("sweep", "--case", "EE", "--min", "0.5", "--max", "2", "--n", "4", "--json")
    assert [row["U"] for row in rows] == [0.5, 1.0, 1.5, 2.0]
    ratios = [row["stress_ratio"] for row in rows]
    assert ratios == sorted(ratios, reverse=True)  # EE: velocity weakening


def test_sweep_along_H_matches_single_solves(shearband_json):
    rows = shearband_json("sweep", "--case", "BB", "--U", "1", "--along", "H", "--min", "5", "--max", "15", "--n", "3",
                          "--json")
    from theory import solve
    for row in rows:
        assert row["stress_ratio"] == pytest.approx(solve("BB", 1.0, H=row["H"]).stress_ratio, rel=1e-9)


def test_simple_shear_and_transition_commands(shearband, shearband_json):
    r = shearband("simple-shear", "--nu", "0.55", "0.587", "--json")
    d = json.loads(r.stdout)
    assert d["rows"][-1]["stress_ratio"] == pytest.approx(d["yield_stress_ratio"], rel=1e-12)
    assert d["rows"][-1]["inertial_parameter"] == 0.0
    d = shearband_json("transition", "--H", "10", "--json")
    assert d["U_ri"] < d["U_split"] < d["U_fill"]
    assert shearband("transition", "--H", "-1").returncode == 2
