"""`shearband validate`: the chain on a tiny scene, its report and results file, the reuse of
finished stages on a second run, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import comparison.pipeline.validate
from comparison.pipeline import validate as V
from helpers import tiny_toml
from theory import solve
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
SHEARBAND = [sys.executable, "-m", "comparison.cli.main"]

TINY = tiny_toml("vtiny", 1.0)


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    base = tmp_path_factory.mktemp("validate")
    (base / "vtiny.toml").write_text(TINY)
    scene = Scene.load(base / "vtiny.toml")
    lines = []
    t0 = time.perf_counter()
    res = V.validate(scene, base / "report", np=1, progress=False, say=lines.append)
    return scene, base, res, lines, time.perf_counter() - t0


pytestmark = pytest.mark.dem


def test_first_run_does_every_stage_and_shows_progress(done):
    scene, base, res, lines, _ = done
    assert res.ran == list(V.STAGES) and res.skipped == []
    for stage in V.STAGES:   # a line when each stage starts and one when it ends
        assert any(f"] {stage:8} ..." in ln for ln in lines), stage
        assert any(f"] {stage:8} done in" in ln for ln in lines), stage
    out = res.out
    for name in ("scene.toml", "theory.json", "profiles.h5", "comparison.json", "profiles.png", "sweep.png",
                 "report.md", "results.h5", "stages.json", "run/summary.json", "run/deck.in"):
        assert (out / name).is_file(), name
    assert not list(out.glob(".*tmp*")), "a temporary file was left behind"


def test_numbers_come_from_the_dem_run_and_an_independent_solve(done):
    scene, base, res, _, _ = done
    summary = json.loads((res.out / "run" / "summary.json").read_text())
    direct = solve("BB", 1.0, H=5.0)            # the paper's material and psi = pi/4, solved here
    rows = {r["quantity"]: r for r in res.comparison["rows"]}
    assert rows["s/p"]["dem"] == pytest.approx(summary["stress_ratio"]["mean"], rel=1e-12)
    assert rows["s/p"]["dem_se"] == pytest.approx(summary["stress_ratio"]["se"], rel=1e-12)
    assert rows["s/p"]["theory"] == pytest.approx(direct.stress_ratio, rel=1e-9)
    assert rows["delta/d"]["theory"] == pytest.approx(direct.thickness, rel=1e-9)
    # delta_DEM = centre-plane gap less one diameter (walls' tangent planes)
    gap = summary["gap"]["y_wall_top"] - summary["gap"]["y_wall_bottom"]
    assert rows["delta/d"]["dem"] == pytest.approx(gap - 1.0, rel=1e-12)
    assert rows["s/p"]["distance"] == pytest.approx(summary["stress_ratio"]["mean"] / direct.stress_ratio - 1, rel=1e-9)
    for r in rows.values():
        if r["distance"] is not None:
            assert r["verdict"] == ("pass" if abs(r["distance"]) <= r["tolerance"] else "fail")


def test_report_names_run_versions_verdicts_figures_and_stage_times(done):
    scene, _, res, _, _ = done
    md = res.report.read_text()
    assert scene.hash in md
    assert "| run | U | quantity | DEM |" in md
    for q in ("s/p", "delta/d", "nu (core)", "u/U (core)", "T^1/2 (core)"):
        assert f"| {q} |" in md
    assert "![profiles](profiles.png)" in md and "(sweep.png)" in md
    assert "LAMMPS (" in md and "- numpy:" in md
    markers = json.loads((res.out / "stages.json").read_text())
    timing = md.split("## Time in each stage", 1)[1].splitlines()
    for stage in V.STAGES[:-1]:
        line = next(ln for ln in timing if ln.startswith(f"| {stage} |"))
        assert f"{markers[stage]['seconds']:.1f}" in line
    # the run stage's recorded time covers the LAMMPS wall time that dem measured
    summary = json.loads((res.out / "run" / "summary.json").read_text())
    assert markers["run"]["seconds"] >= summary["wall_time_s"]


def test_results_h5_carries_scene_hash_versions_and_the_numbers(done):
    scene, _, res, _, _ = done
    theory = json.loads((res.out / "theory.json").read_text())
    with h5py.File(res.results, "r") as h5:
        assert h5.attrs["scene_hash"] == scene.hash
        assert json.loads(h5.attrs["scene"])["H"] == 5.0
        versions = json.loads(h5.attrs["versions"])
        assert "numpy" in versions and versions["lammps (run)"].startswith("LAMMPS")
        np.testing.assert_array_equal(h5["theory/nu"][()], np.array(theory["profiles"]["nu"]))
        assert json.loads(h5["comparison"].attrs["rows"]) == res.comparison["rows"]
        assert json.loads(h5["dem"].attrs["summary"])["scene_hash"] == scene.hash
        nu = h5["dem/nu"][()]
        # hold-up from the DEM profile: H = (6/pi) sum nu dy over the flowing spheres
        dy = float(np.diff(h5["dem/y"][()])[0])
        assert (6 / math.pi) * np.nansum(nu) * dy == pytest.approx(5.0, rel=0.02)


def test_second_run_skips_every_stage_and_starts_no_lammps(done, monkeypatch):
    scene, base, res, _, _ = done

    def boom(*a, **k):
        raise AssertionError("dem.run called on a finished run")

    monkeypatch.setattr(comparison.pipeline.validate, "run", boom)
    before = {p.name: p.stat().st_mtime_ns for p in res.out.iterdir() if p.is_file()}
    lines = []
    again = V.validate(scene, res.out, np=1, progress=False, say=lines.append)
    assert again.ran == [] and again.skipped == list(V.STAGES)
    assert all("skipped" in ln for ln in lines[1:])
    after = {p.name: p.stat().st_mtime_ns for p in res.out.iterdir() if p.is_file() and p.name in before}
    changed = sorted(k for k in before if after.get(k) != before[k] and k != "scene.toml")
    assert changed == []
    assert again.comparison == res.comparison


def test_a_lost_output_redoes_that_stage_and_those_after_it_only(done, monkeypatch):
    scene, base, res, _, _ = done

    monkeypatch.setattr(comparison.pipeline.validate, "run", lambda *a, **k: (_ for _ in ()).throw(AssertionError("dem.run called")))
    (res.out / "profiles.h5").unlink()
    again = V.validate(scene, res.out, np=1, progress=False, say=lambda s: None)
    assert again.skipped == ["theory", "deck", "run"]
    assert again.ran == ["extract", "compare", "report"]
    assert again.comparison["rows"] == res.comparison["rows"]   # same frames, same numbers


def test_a_finished_run_keeps_its_deck_when_the_stages_before_it_run_again(done):
    scene, base, res, _, _ = done
    deck = res.out / "run" / "deck.in"
    before = deck.stat().st_mtime_ns
    (res.out / "theory.json").unlink()
    lines = []
    again = V.validate(scene, res.out, np=1, progress=False, say=lines.append)
    assert again.ran == list(V.STAGES)
    assert deck.stat().st_mtime_ns == before
    assert any("] deck     done" in ln and "kept (the run in" in ln for ln in lines), lines
    assert again.comparison["rows"] == res.comparison["rows"]


def test_a_run_made_by_another_deck_is_reused_and_said_so(done, caplog):
    import dem

    scene, base, res, _, _ = done
    deck = res.out / "run" / "deck.in"
    text = deck.read_text()
    try:
        deck.write_text(text.replace("run             ${n_seg}", "run             ${n_seg}  # older", 1))
        lines = []
        again = V.validate(scene, res.out, np=1, progress=False, say=lines.append)
        assert again.ran == []
        assert any("note:" in ln and "another version of the deck" in ln for ln in lines), lines
        with caplog.at_level("WARNING", logger="dem.runner"):
            assert dem.run(scene, res.out / "run", np=1, progress=False, exact=True) == again.summary
        assert "another version of the deck" in caplog.text
    finally:
        deck.write_text(text)
    lines = []
    V.validate(scene, res.out, np=1, progress=False, say=lines.append)
    assert not any("note:" in ln for ln in lines)


def test_a_marker_of_another_scene_is_not_trusted(done, monkeypatch):
    scene, base, res, _, _ = done
    markers = json.loads((res.out / "stages.json").read_text())
    markers["compare"]["scene_hash"] = "0" * 64
    (res.out / "stages.json").write_text(json.dumps(markers))
    again = V.validate(scene, res.out, np=1, progress=False, say=lambda s: None)
    assert again.ran == ["compare", "report"]


def test_a_model_file_solves_with_its_forms_and_reuses_the_run(done, monkeypatch, tmp_path):
    from theory import modelfile
    from theory.model import F0Paper, G0Paper

    scene, base, res, _, _ = done

    monkeypatch.setattr(comparison.pipeline.validate, "run", lambda *a, **k: (_ for _ in ()).throw(AssertionError("dem.run called")))
    path = tmp_path / "model.toml"
    path.write_text(modelfile.dumps(modelfile.mapping(0.7, 0.53, G0Paper(0.6), F0Paper(coeff=2.0))))
    run_summary = (res.out / "run" / "summary.json").stat().st_mtime_ns
    lines = []
    m = V.validate(scene, res.out, np=1, progress=False, say=lines.append, model=path)
    spec = modelfile.load(path)
    assert m.out == res.out / f"model-{spec.hash[:12]}"
    assert (res.out / "run" / "summary.json").stat().st_mtime_ns == run_summary      # the same DEM run
    assert m.summary["stress_ratio"] == res.summary["stress_ratio"]
    theory = json.loads((m.out / "theory.json").read_text())["summary"]
    want = solve(scene.case, scene.U, H=scene.H, psi=scene.psi, g0=G0Paper(0.6), f0=F0Paper(coeff=2.0))
    assert theory["stress_ratio"] == pytest.approx(want.stress_ratio, rel=1e-9)
    assert abs(theory["stress_ratio"] / solve(scene.case, scene.U, H=scene.H, psi=scene.psi).stress_ratio - 1) > 0.02
    assert "model file" in (m.out / "report.md").read_text()
    # the paper-model report is untouched, and a second call with the model skips every stage
    again = V.validate(scene, res.out, np=1, progress=False, say=lambda s: None, model=path)
    assert again.ran == []
    # a model of another material is refused before any work
    path.write_text(modelfile.dumps(modelfile.mapping(0.7, 0.7, G0Paper(0.6), F0Paper())))
    with pytest.raises(ParameterError, match="epsilon"):
        V.validate(scene, res.out, np=1, progress=False, say=lambda s: None, model=path)


def test_cli_second_run_json(done):
    scene, base, res, _, _ = done
    p = subprocess.run(SHEARBAND + ["validate", str(base / "vtiny.toml"), "--out", str(res.out), "--np", "1",
                                    "--json"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["skipped"] == list(V.STAGES)
    assert data["summary"]["dem_stress_ratio"] == pytest.approx(res.row()["dem_stress_ratio"])
    assert "[6/6] report   skipped" in p.stderr


@pytest.mark.parametrize("argv, word", [
    (["inputs/paper-bb-h10.toml"], "dem"),                       # theory-only scene
    (["inputs/validate-bb-small.toml", "--np", "0"], "--np"),
    (["inputs/validate-bb-small.toml", "--max-time", "-5"], "max_time"),
    (["inputs/no-such-scene.toml"], "scene"),
])
def test_bad_input_is_one_line_naming_the_parameter(argv, word, tmp_path):
    p = subprocess.run(SHEARBAND + ["validate"] + argv + ["--out", str(tmp_path / "r")], capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and word in p.stderr
    assert not (tmp_path / "r" / "run").exists()


def test_another_scene_into_the_same_report_folder_is_refused(done):
    scene, base, res, _, _ = done
    import dataclasses

    other = dataclasses.replace(scene, U=2.0)
    with pytest.raises(ParameterError, match="--out"):
        V.validate(other, res.out, np=1, progress=False, say=lambda s: None)


@pytest.mark.slow
def test_default_scene_finishes_under_ten_minutes(tmp_path):
    """The README's main command on its default scene (2 cores, the machine otherwise idle)."""
    scene = Scene.load(ROOT / "inputs" / "validate-bb-small.toml")
    t0 = time.perf_counter()
    res = V.validate(scene, tmp_path / "r", progress=False, say=lambda s: None)
    assert res.ran == list(V.STAGES)
    assert time.perf_counter() - t0 < 600
