"""Finding and reading results: the run folder that ``dem run`` names, numbers printed to the
precision of their error, and HDF5 datasets that say their units and meaning."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from comparison.cli.main import main
from theory.kit.numfmt import format_pm, to_error
from theory.kit.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "tests" / "data" / "comparison" / "run"


# ---------------------------------------------------------------------- dem run names its folder
@pytest.fixture
def finished_run(tmp_path) -> Path:
    """A copy of the short real run, in the folder `dem run --out tmp_path` makes for its scene,
    its summary completed with what `dem run` prints (read back, no LAMMPS)."""
    scene = Scene.load(RUN / "scene.toml")
    folder = tmp_path / f"{scene.name}-{scene.short_hash}"
    shutil.copytree(RUN, folder)
    s = json.loads((folder / "summary.json").read_text())
    for wall in ("top", "bottom"):
        s["pressure_measured"][wall]["se"] = 0.01
    s.update(t_production=40.0, stop_reason="max_time", wall_time_s=12.0, regime={"in_theory_regime": True})
    (folder / "summary.json").write_text(json.dumps(s))
    return folder


def test_dem_run_prints_its_run_folder_last(finished_run, capsys):
    scene = finished_run / "scene.toml"
    assert main(["dem", "run", str(scene), "--out", str(finished_run.parent), "--no-progress"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == str(finished_run) and out[0].startswith("s/p = ")


def test_dem_run_json_names_its_run_folder(finished_run, main_json):
    js = main_json(["dem", "run", str(finished_run / "scene.toml"), "--out", str(finished_run), "--exact-out",
                    "--json"])
    assert js["run_folder"] == str(finished_run) and js["complete"] is True
    assert "run_folder" not in json.loads((finished_run / "summary.json").read_text())


# ---------------------------------------------------------------------- values to the precision of their error
@pytest.mark.parametrize("value, se, text", [
    (0.49608, 0.01380, "0.496 ± 0.014"),           # the error to 2 digits, the value to its decimal place
    (1234.5, 0.0012, "1234.5000 ± 0.0012"),         # a value known better than its digits
    (1234.5, 56.7, "1235 ± 57"),                    # halves round away from zero
    (12345.0, 567.0, "12350 ± 570"),                # an error above 100: the value to the tens
    (0.5, 0.0996, "0.50 ± 0.10"),                   # an error that rounds up to the next power of ten
    (-0.0123, 0.0045, "-0.0123 ± 0.0045"),
    (-0.0001, 0.01, "0.000 ± 0.010"),               # no "-0.000"
    (0.49608, 0.0, "0.4961 ± 0"),                   # an error of 0: the value to the default 4 digits
    (0.49608, math.nan, "0.4961"),                  # no error: the value alone
    (0.49608, None, "0.4961"),
    (math.nan, 0.01380, "-"),                       # no value
])
def test_a_value_prints_to_the_precision_of_its_error(value, se, text):
    assert format_pm(value, se) == text


def test_a_signed_value_and_separate_columns_follow_the_same_rule():
    assert format_pm(0.0123, 0.0045, "+.4f") == "+0.0123 ± 0.0045"
    assert format_pm(0.0123, math.inf, "+.4f") == "+0.0123"
    assert to_error(5.20255822432342, 1.959043510001246e-05) == ("5.202558", "0.000020")
    assert to_error(None, 0.0138) == ("-", "0.014")


def test_the_comparison_table_prints_the_dem_value_to_its_error():
    from comparison.bb.compare import markdown_table

    class C:
        U, name, scene = 2.0, "run", None
        rows = [{"quantity": "s/p", "dem": 0.49608, "dem_se": 0.01380, "theory": 0.4093, "distance": 0.212,
                 "measure": "relative error", "tolerance": 0.1, "verdict": "fail"}]

    assert "| run | 2 | s/p | 0.496 | 0.014 | 0.4093 | +0.212 |" in markdown_table([C()])


# ---------------------------------------------------------------------- HDF5 datasets say their units and meaning
@pytest.fixture(scope="module")
def extracted():
    from comparison.measure.extract import extract_run
    from dem.runfolder import RunFolder

    rf = RunFolder.open(RUN)
    return rf, extract_run(rf)


def _datasets(path) -> dict:
    """name -> attributes of every dataset of an HDF5 file."""
    import h5py

    found = {}

    def visit(name, obj):          # returns None, so that visititems goes on
        if isinstance(obj, h5py.Dataset):
            found[name] = dict(obj.attrs)

    with h5py.File(path, "r") as h5:
        h5.visititems(visit)
    return found


def _assert_described(found: dict, expected: set) -> None:
    assert expected <= set(found), expected - set(found)
    for name, attrs in found.items():
        for key in ("units", "description"):
            value = attrs.get(key)
            assert isinstance(value, str) and value.strip(), (name, key, value)
        if "sigma" in name.rsplit("/", 1)[-1] or name in ("sums/kin", "sums/contact"):
            assert "compressive positive" in attrs["description"], name


def test_every_dataset_of_profiles_h5_has_units_and_a_description(extracted, tmp_path):
    _, prof = extracted
    prof.to_hdf5(tmp_path / "profiles.h5")
    found = _datasets(tmp_path / "profiles.h5")
    _assert_described(found, {"edges", "y", "block_steps", "sums/kin", "sums/contact", "profiles/sigma_xy",
                               "profiles/sigma_yy_se", "profiles/sigma", "profiles/T"})
    assert found["profiles/sigma_xy"]["units"] == "p" and found["profiles/u"]["units"] == "(p/rho)^1/2"


def test_every_dataset_of_results_h5_has_units_and_one_origin_of_y(extracted, tmp_path):
    import types

    import h5py
    import numpy as np

    from comparison.bb.compare import compare_run
    from comparison.pipeline.validate import solution_record, write_results_h5
    from theory import solve_scene

    rf, prof = extracted
    sol = solve_scene(rf.scene)
    comp = compare_run(rf, prof, solution=sol, walls=False)
    chain = types.SimpleNamespace(out=tmp_path, scene=rf.scene, markers={}, theory_record=lambda: solution_record(sol),
                                  comparison_value=lambda: comp, dem_profiles=lambda: prof,
                                  dem_summary=lambda: rf.summary)
    path = write_results_h5(chain)
    found = _datasets(path)
    _assert_described(found, {"theory/y", "theory/Q", "dem/y", "dem/sigma_xy", "comparison/y",
                              "comparison/theory_y"})
    ys = ("theory/y", "dem/y", "comparison/y", "comparison/theory_y")
    assert len({found[y]["origin"] for y in ys}) == 1 and "lower boundary" in found["theory/y"]["origin"]
    # the theory's lower boundary is half a diameter above the bottom wall's sphere centres (summary.json)
    y0 = json.loads((RUN / "summary.json").read_text())["gap"]["y_wall_bottom"] + 0.5
    with h5py.File(path, "r") as h5:
        np.testing.assert_allclose(h5["dem/y"][()], prof.y - y0, rtol=0, atol=1e-12)
        assert h5["dem/y"].attrs["origin_in_run"] == pytest.approx(y0)
        assert h5["theory/y"][0] == pytest.approx(0.0, abs=1e-12)


def test_every_dataset_of_paper_h5_has_units_and_a_description(tmp_path):
    from theory.figures import write_h5
    from theory.paper import paper_curves

    write_h5(paper_curves(2), tmp_path / "paper.h5")
    found = _datasets(tmp_path / "paper.h5")
    _assert_described(found, {"EE/U", "EE/stress_ratio", "EE/status", "fig5/U=0.5/Q", "fig6/bed_thickness"})


def test_a_dataset_needs_units_and_a_description(tmp_path):
    import h5py

    from theory.kit.provenance import write_dataset

    with h5py.File(tmp_path / "x.h5", "w") as h5:
        with pytest.raises(ValueError, match="units and description"):
            write_dataset(h5, "y", [0.0, 1.0], "", "positions")
        assert "y" not in h5
