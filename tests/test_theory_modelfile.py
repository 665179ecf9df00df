"""Model files: round trip, one-line errors, and ``--model`` doing what the fitted forms say."""

import json
from pathlib import Path

import numpy as np
import pytest

from theory import solve
from theory.f2forms import F2Cutoff, F2Power, F2Scale
from theory.kit.errors import ParameterError
from theory.model import F0Paper, G0Paper, Model
from theory import modelfile
from helpers import cli

ROOT = Path(__file__).resolve().parents[1]
#: The f2 of the model files whose every form's parameters are changed.
POWER_F2 = F2Power(1.2, 0.1)


def _write(tmp_path, g0=G0Paper(0.6), f0=F0Paper(coeff=2.0), f2_scale=1.0, **extra):
    text = modelfile.dumps(modelfile.mapping(0.7, 0.53, g0, f0, f2_scale, **extra), header="test model")
    path = tmp_path / "model.toml"
    path.write_text(text)
    return path


def test_round_trip(tmp_path):
    extra = {"fit": {"parameters": ["g0.nu_s", "f0.coeff"], "se": [1e-3, 0.1], "correlation": [[1.0, -0.3],
                                                                                                  [-0.3, 1.0]],
                     "chi2_reduced": 1.2},
             "runs": [{"name": "a", "scene_hash": "ab" * 32, "role": "fit"}, {"name": "b", "role": "holdout"}],
             "software": {"shearband": "0.1.0"}}
    path = _write(tmp_path, G0Paper(0.6012345678901234), F0Paper(coeff=2.123456789, exponent=1.7), 1.25, **extra)
    spec = modelfile.load(path)
    assert spec.g0 == G0Paper(0.6012345678901234)          # floats written with repr: exact
    assert spec.f0 == F0Paper(coeff=2.123456789, exponent=1.7)
    assert (spec.e, spec.epsilon, spec.f2_scale) == (0.7, 0.53, 1.25)
    assert spec.fit["correlation"] == [[1.0, -0.3], [-0.3, 1.0]]
    assert [r["role"] for r in spec.runs] == ["fit", "holdout"]
    again = tmp_path / "again.toml"
    again.write_text(modelfile.dumps(modelfile.mapping(spec.e, spec.epsilon, spec.g0, spec.f0, spec.f2_scale,
                                                       fit=spec.fit, runs=spec.runs, software={"shearband": "0.1.0"})))
    assert modelfile.load(again) == spec
    m = spec.model()
    assert m.nu_s == 0.6012345678901234 and m.f2_scale == 1.25


@pytest.mark.parametrize("f2, edit, key", [
    (1.0, lambda t: t.replace('form = "G0Paper"', 'form = "G0Other"'), "g0.form"),
    (1.0, lambda t: t.replace("nu_s = 0.6", "nu_s = 0.7"), "g0.nu_s"),
    (1.0, lambda t: t.replace("coeff = 2.0\n", ""), "f0.coeff"),
    (1.0, lambda t: t.replace("coeff = 2.0", "coeff = 2.0\nbogus = 1"), "f0.bogus"),
    (1.0, lambda t: t.replace("format = 1", "format = 7"), "format"),
    (1.0, lambda t: t.replace("epsilon = 0.53", 'epsilon = "x"'), "material.epsilon"),
    (1.0, lambda t: t + "\n[extra]\na = 1\n", "extra"),
    (1.0, lambda t: t.replace("[g0]", "[g0"), "not valid TOML"),
    # every form's parameters are range-checked at load (a file with a power f2: all the forms)
    (POWER_F2, lambda t: t.replace("nu_c = 0.64", "nu_c = 0.59"), "f0.nu_c"),          # nu_c below nu_s = 0.6
    (POWER_F2, lambda t: t.replace("nu_0 = 0.49", "nu_0 = 0.64"), "f0.nu_0"),          # nu_0 not below nu_c
    (POWER_F2, lambda t: t.replace("coeff = 2.0", "coeff = 0.0"), "f0.coeff"),
    (POWER_F2, lambda t: t.replace("exponent = 1.5", "exponent = -1.5"), "f0.exponent"),
    (POWER_F2, lambda t: t.replace('form = "F2Power"', 'form = "F2Other"'), "f2.form"),
    (POWER_F2, lambda t: t.replace("exponent = 0.1\n", "exponent = -0.1\n"), "f2.exponent"),
    (POWER_F2, lambda t: t.replace("exponent = 0.1\n", "exponent = 0.1\ncutoff = 0.1\n"), "f2.cutoff"),
    (POWER_F2, lambda t: t.replace("scale = 1.2", "scale = 0"), "f2.scale"),
])
def test_bad_files_are_one_line_errors(tmp_path, f2, edit, key):
    path = _write(tmp_path, f2_scale=f2)
    path.write_text(edit(path.read_text()))
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        modelfile.load(path)
    if key == "g0.nu_s":   # and on the command line: one line, exit code 2
        r = cli("solve", "--case", "BB", "--U", "1", "--model", str(path))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "g0.nu_s" in r.stderr and "Traceback" not in r.stderr
    if key == "f0.nu_c":   # the "converged" s/p of f0 negative in (nu_c, nu_s) is refused: one line, exit 2
        r = cli("simple-shear", "--I", "0.1", "--model", str(path))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "f0.nu_c" in r.stderr


@pytest.mark.long
def test_model_changes_solve_as_the_forms_say(tmp_path):
    path = _write(tmp_path)
    r = cli("solve", "--case", "BB", "--U", "1", "--H", "10", "--model", str(path), "--json")
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    want = solve("BB", 1.0, H=10, g0=G0Paper(0.6), f0=F0Paper(coeff=2.0))
    paper = solve("BB", 1.0, H=10)
    assert got["stress_ratio"] == pytest.approx(want.stress_ratio, rel=1e-10)
    assert got["thickness"] == pytest.approx(want.thickness, rel=1e-10)
    assert abs(got["stress_ratio"] / paper.stress_ratio - 1) > 0.05
    assert got["nu_s"] == 0.6
    # a scene of another material is refused, naming the mismatch
    r = cli("solve", "--case", "BB", "--U", "1", "--mu", "0.1", "--model", str(path))
    assert r.returncode == 2 and "epsilon" in r.stderr
    # sweep takes it too, along U and along H
    r = cli("sweep", "--case", "BB", "--U", "1", "--along", "H", "--min", "10", "--max", "12", "--n", "2",
                "--model", str(path), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)[0]["stress_ratio"] == pytest.approx(want.stress_ratio, rel=1e-8)
    assert cli("sweep", "--case", "BB", "--U", "1", "--along", "e", "--model", str(path)).returncode == 2


def test_simple_shear_by_inertial_number_with_a_model(tmp_path):
    r = cli("simple-shear", "--I", "0.01", "0.1", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["rows"]
    assert [set(("I", "nu", "stress_ratio", "temperature")) <= set(x) for x in rows] == [True, True]
    m = Model()
    for x in rows:   # the state printed lies on the theory's I(nu) and s/p(nu)
        ratio, inertial = m.simple_shear(np.array([x["nu"]]))
        assert inertial[0] == pytest.approx(x["I"], rel=1e-8)
        assert ratio[0] == pytest.approx(x["stress_ratio"], rel=1e-12)
        assert x["temperature"] == pytest.approx(1 / m.f1(x["nu"]), rel=1e-8)
    # an f2 scale k multiplies s/p of simple shear by k^(2/3) at fixed nu: (f2/f1)(f3/(f0 f2))^(1/3)
    path = _write(tmp_path, G0Paper(0.587), F0Paper(), f2_scale=1.2)
    r = cli("simple-shear", "--nu", "0.55", "--model", str(path), "--json")
    scaled = json.loads(r.stdout)["rows"][0]["stress_ratio"]
    assert scaled == pytest.approx(m.simple_shear(np.array([0.55]))[0][0] * 1.2 ** (2 / 3), rel=1e-12)
    assert cli("simple-shear", "--I", "0", "--json").returncode == 2
    assert cli("simple-shear", "--I", "0.1", "--nu", "0.5").returncode == 2


def test_compare_with_a_model_uses_its_forms(tmp_path, capsys):
    from comparison.bb.compare import compare_run
    from dem.runfolder import RunFolder
    from comparison.cli.main import main

    run = ROOT / "tests" / "data" / "comparison" / "run"
    path = _write(tmp_path)
    assert main(["compare", str(run), "--out", str(tmp_path / "cmp"), "--model", str(path), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["runs"][0]
    rf = RunFolder.open(run)
    want = solve(rf.scene.case, rf.scene.U, H=rf.scene.H, psi=rf.scene.psi, g0=G0Paper(0.6), f0=F0Paper(coeff=2.0))
    assert got["theory"]["stress_ratio"] == pytest.approx(want.stress_ratio, rel=1e-9)
    plain = compare_run(rf)
    assert abs(got["theory"]["stress_ratio"] / plain.to_dict()["theory"]["stress_ratio"] - 1) > 0.01
    assert "model file" in (tmp_path / "cmp" / "comparison.md").read_text()


def test_f2_forms_round_trip_and_a_plain_scale_reads_as_f2scale(tmp_path):
    for form in (F2Power(1.1234567891, 0.0512345), F2Cutoff(1.05, 0.3, 0.004), F2Scale(1.3)):
        path = _write(tmp_path, f2_scale=form)
        spec = modelfile.load(path)
        assert spec.f2 == form and spec.model().f2_form == form
        assert spec.f2_scale == form.scale
        assert ("f2" in spec.summary()) == (not isinstance(form, F2Scale))
    # a file with only a scale under [f2] (no form) is an F2Scale; its hash is that of the same F2Scale
    path = _write(tmp_path, f2_scale=1.3)
    text = path.read_text()
    assert 'form = "F2Scale"' in text
    plain = tmp_path / "plain.toml"
    plain.write_text(text.replace('form = "F2Scale"\n', "").replace("scale = 1.3", "scale = 1.3\nscale_se = 0.01"))
    old = modelfile.load(plain)
    assert old.f2 == F2Scale(1.3) and old.hash == modelfile.load(path).hash


def test_simple_shear_with_a_power_f2_has_no_yield_ratio(tmp_path):
    path = _write(tmp_path, G0Paper(0.587), F0Paper(), f2_scale=F2Power(1.2, 0.1))
    r = cli("simple-shear", "--model", str(path), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["yield_stress_ratio"] is None and d["model"]["f2"] == {"form": "F2Power", "scale": 1.2, "exponent": 0.1}
    assert d["rows"][-1]["nu"] == pytest.approx(0.587) and d["rows"][-1]["stress_ratio"] is None
    r = cli("simple-shear", "--model", str(path))
    assert r.returncode == 0 and "yield stress ratio: none" in r.stdout and "diverges at nu_s" in r.stdout
