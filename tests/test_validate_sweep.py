"""`shearband sweep-dem` and `gather`: scenes run several at a time within the cores, their
summaries gathered into one table and figure; the band thickness beside a central bed; jobs
and cores; bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from comparison.pipeline.gather import band_thickness, gather
from comparison.pipeline.sweeps import plan_jobs, run_sweep
from helpers import tiny_toml
from theory import solve
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
SHEARBAND = [sys.executable, "-m", "comparison.cli.main"]


# ---------------------------------------------------------------------- no LAMMPS
@pytest.mark.parametrize("jobs, np_, cores, expect", [(None, 1, 2, 2), (None, 2, 2, 1), (1, 1, 2, 1),
                                                      (None, 1, 8, 3), (None, 3, 8, 2)])
def test_jobs_fill_the_cores_and_no_more(jobs, np_, cores, expect):
    assert plan_jobs(3, jobs, np_, n_cores=cores) == expect


@pytest.mark.parametrize("jobs, np_, word", [(3, 1, "--jobs"), (2, 2, "--jobs"), (None, 3, "--np"), (0, 1, "--jobs")])
def test_too_many_jobs_or_ranks_name_the_option(jobs, np_, word):
    with pytest.raises(ParameterError, match=word):
        plan_jobs(3, jobs, np_, n_cores=2)


def _piecewise(delta=20.0, bed=6.0, h=0.25):
    """u/U of two BE bands on a central bed: linear 0 -> 1/2 over each band, flat on the bed."""
    y = np.arange(h / 2, delta, h)
    band = (delta - bed) / 2
    u = np.where(y < band, 0.5 * y / band, np.where(y > band + bed, 0.5 + 0.5 * (y - band - bed) / band, 0.5))
    return y, u


def test_band_thickness_of_two_bands_on_a_bed():
    y, u = _piecewise(delta=20.0, bed=6.0)
    r = band_thickness(y, u, 20.0)
    assert r["has_bed"]
    # the running mean over 1 d eats half a diameter of each edge of the bed, at most
    assert r["bed"] == pytest.approx(6.0, abs=1.0)
    assert r["band"] == pytest.approx(7.0, abs=0.5)


def test_band_thickness_with_noise_still_finds_the_bed():
    y, u = _piecewise(delta=30.0, bed=10.0)
    rng = np.random.default_rng(1)
    r = band_thickness(y, u + rng.normal(0, 0.002, y.size), 30.0)
    assert r["has_bed"] and r["band"] == pytest.approx(10.0, abs=1.0)


def test_a_linear_profile_has_no_bed():
    y = np.arange(0.125, 10, 0.25)
    r = band_thickness(y, 0.1 + 0.8 * y / 10, 10.0)
    assert not r["has_bed"] and r["band"] == 5.0


def test_band_thickness_needs_bins():
    with pytest.raises(ParameterError, match="profile"):
        band_thickness([1.0, 2.0], [0.1, 0.2], 3.0)


def test_gather_refuses_a_folder_that_is_neither(tmp_path):
    with pytest.raises(ParameterError, match="RUN_DIR"):
        gather([tmp_path], tmp_path / "g")
    p = subprocess.run(SHEARBAND + ["gather", str(tmp_path), "--out", str(tmp_path / "g")], capture_output=True,
                       text=True, cwd=ROOT)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "RUN_DIR" in p.stderr


def test_sweep_refuses_theory_only_scenes_before_any_run(tmp_path):
    p = subprocess.run(SHEARBAND + ["sweep-dem", "inputs/validate-bb-small.toml", "inputs/paper-bb-h10.toml",
                                    "--root", str(tmp_path / "v"), "--out", str(tmp_path / "s")],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and "dem" in p.stderr
    assert not (tmp_path / "v").exists()


# ---------------------------------------------------------------------- two tiny runs at once


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    base = tmp_path_factory.mktemp("sweep")
    paths = []
    for name, U in (("stiny-a", 0.8), ("stiny-b", 1.6)):
        (base / f"{name}.toml").write_text(tiny_toml(name, U))
        paths.append(base / f"{name}.toml")
    scenes = [Scene.load(p) for p in paths]
    lines = []
    res = run_sweep(scenes, root=base / "validate", out=base / "sweep", jobs=2, np=1, say=lines.append)
    return base, scenes, res, lines


@pytest.mark.dem
@pytest.mark.long
class TestTwoTinyRunsAtOnce:
    """The sweep of the ``swept`` fixture: two tiny scenes run side by side, their reports gathered."""

    def test_sweep_runs_both_scenes_at_once(self, swept):
        base, scenes, res, lines = swept
        assert res["failed"] == [] and res["jobs"] == 2
        spans = []
        for s in scenes:
            m = json.loads((base / "validate" / f"{s.name}-{s.short_hash}" / "stages.json").read_text())
            end = datetime.fromisoformat(m["run"]["finished"]).timestamp()
            spans.append((end - m["run"]["seconds"], end))
        (a0, a1), (b0, b1) = spans
        overlap = min(a1, b1) - max(a0, b0)
        assert overlap > 0.5 * min(a1 - a0, b1 - b0), spans     # the two DEM runs ran side by side
        assert sum("[1/2]" in ln or "[2/2]" in ln for ln in lines) == 2

    def test_gathered_rows_are_the_runs_numbers_beside_the_theory(self, swept):
        base, scenes, res, _ = swept
        rows = {r["name"]: r for r in res["rows"]}
        assert sorted(rows) == ["stiny-a", "stiny-b"]
        for s in scenes:
            summary = json.loads((base / "validate" / f"{s.name}-{s.short_hash}" / "run" / "summary.json").read_text())
            r = rows[s.name]
            assert r["dem_stress_ratio"] == pytest.approx(summary["stress_ratio"]["mean"], rel=1e-12)
            assert r["theory_stress_ratio"] == pytest.approx(solve("BB", s.U, H=5.0).stress_ratio, rel=1e-9)
        md = (base / "sweep" / "sweep.md").read_text()
        assert "| stiny-a | BB | 5 | 0.8 |" in md and "| stiny-b | BB | 5 | 1.6 |" in md
        assert (base / "sweep" / "sweep.png").stat().st_size > 10_000
        data = json.loads((base / "sweep" / "sweep.json").read_text())
        curve = data["theory"]["BB H=5"]
        # the theory curve passes through the theory value of each run
        for s in scenes:
            assert float(np.interp(s.U, curve["U"], curve["stress_ratio"])) == pytest.approx(
                rows[s.name]["theory_stress_ratio"], rel=2e-3)

    def test_gather_of_bare_run_folders_gives_the_same_rows(self, swept, tmp_path):
        base, scenes, res, _ = swept
        runs = [base / "validate" / f"{s.name}-{s.short_hash}" / "run" for s in scenes]
        again = gather(runs, tmp_path / "g")
        by = {r["name"]: r for r in again["rows"]}
        for r in res["rows"]:
            assert by[r["name"]]["dem_stress_ratio"] == pytest.approx(r["dem_stress_ratio"], rel=1e-12)
            assert by[r["name"]]["dem_thickness"] == pytest.approx(r["dem_thickness"], rel=1e-12)

    def test_gather_allow_missing_lists_the_unfinished(self, swept, tmp_path):
        base, scenes, res, _ = swept
        empty = tmp_path / "never-ran"
        empty.mkdir()
        d = base / "validate" / f"{scenes[0].name}-{scenes[0].short_hash}"
        p = subprocess.run(SHEARBAND + ["gather", str(d), str(empty), "--out", str(tmp_path / "g"), "--allow-missing",
                                        "--json"], capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert p.returncode == 0, p.stderr
        data = json.loads(p.stdout)
        assert [r["name"] for r in data["rows"]] == [scenes[0].name]
        assert data["missing"][0]["folder"] == str(empty)
        assert "never-ran" in (tmp_path / "g" / "sweep.md").read_text()

    def test_a_second_sweep_reuses_every_report(self, swept, monkeypatch):
        base, scenes, res, _ = swept
        folders = [base / "validate" / f"{s.name}-{s.short_hash}" for s in scenes]
        before = [json.loads((f / "stages.json").read_text()) for f in folders]
        again = run_sweep(scenes, root=base / "validate", out=base / "sweep2", jobs=2, np=1, say=lambda s: None)
        assert again["failed"] == []
        assert [r["dem_stress_ratio"] for r in again["rows"]] == [r["dem_stress_ratio"] for r in res["rows"]]
        # a stage that ran again would have rewritten its marker (time and seconds)
        assert [json.loads((f / "stages.json").read_text()) for f in folders] == before
