"""Finding and reading results: the run folder that ``dem run`` names, numbers printed to the
precision of their error, and HDF5 datasets that say their units and meaning."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from comparison.cli import main
from theory.scene import Scene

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
    js = main_json(["dem", "run", str(finished_run / "scene.toml"), "--out", str(finished_run), "--exact-out", "--json"])
    assert js["run_folder"] == str(finished_run) and js["complete"] is True
    assert "run_folder" not in json.loads((finished_run / "summary.json").read_text())
