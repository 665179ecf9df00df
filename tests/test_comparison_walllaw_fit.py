"""The wall-law fit of comparison.bb.walllaw on points made from a known law (exact and noisy),
and its refusals."""

import math

import numpy as np
import pytest

from comparison.bb.walllaw import WallPoint, fit_wall_law
from theory.kit.errors import ParameterError
from theory.walllaw import PowerLawWall

BUILD = {"wall_layout": "random", "psi": math.pi / 4, "psi_convention": "density", "mu_wall": 0.5, "mu": 0.5}
T_VALUES = np.array([4e-4, 1.2e-3, 3e-3, 6e-3, 1.1e-2, 1.4e-2])


def _points(law, rel=0.1, rng=None, T_rel=0.03):
    pts = []
    for k, T in enumerate(T_VALUES):
        u, D, _ = law.values(T, 0.4)
        du, dD, dT = rel * u, rel * D, T_rel * T
        if rng is not None:   # noise on the measured values and on T itself
            T_meas = T + rng.normal(0, dT)
            u, D = law.values(T_meas, 0.4)[:2]
            u, D, T = u + rng.normal(0, du), D + rng.normal(0, dD), T + rng.normal(0, dT)
        pts.append(WallPoint(f"r{k // 2}", "bottom" if k % 2 == 0 else "top", T, dT, u, du, D, dD, 0.4, 0.56,
                             5.0 * (k + 1), 1.0))
    return pts


def test_exact_points_give_the_law_back():
    law = PowerLawWall(3.0, 0.9, 1.0, 0.8)
    fit = fit_wall_law(_points(law), BUILD)
    assert fit.law.slip_coeff == pytest.approx(3.0, rel=1e-6)
    assert fit.law.dissipation_coeff == pytest.approx(0.9, rel=1e-5)
    assert fit.law.dissipation_exponent == pytest.approx(0.8, rel=1e-5)
    assert fit.freed == ["dissipation_exponent"]          # the default 1/2 misses by far more than the errors
    assert fit.law.slip_exponent == 1.0 and fit.chi2["slip"] == pytest.approx(0.0, abs=1e-12)
    assert fit.law.build == BUILD


def test_the_reported_errors_match_the_scatter_of_noisy_fits():
    law = PowerLawWall(3.0, 0.9, 1.0, 0.8)
    coeffs, ses = [], []
    for seed in range(40):
        fit = fit_wall_law(_points(law, rng=np.random.default_rng(seed)), BUILD, free=("dissipation_exponent",))
        coeffs.append(fit.values[0])
        ses.append(fit.se[0])
    ratio = np.std(coeffs, ddof=1) / np.mean(ses)
    assert 0.6 < ratio < 1.5
    assert abs(np.mean(coeffs) - 3.0) < 3 * np.std(coeffs, ddof=1) / math.sqrt(len(coeffs))


def test_too_few_walls_are_refused():
    with pytest.raises(ParameterError, match="at least two BB runs"):
        fit_wall_law(_points(PowerLawWall(3.0, 0.9))[:2], BUILD)


def test_runs_of_two_builds_are_refused_in_one_line(comparison_run, tmp_path, shearband):
    """The shipped run (a regular wall array) and the same run relabelled as random walls."""
    import shutil

    other = tmp_path / "other"
    shutil.copytree(comparison_run, other)
    toml = other / "scene.toml"
    text = toml.read_text()
    assert 'wall_layout = "regular"' in text
    toml.write_text(text.replace('wall_layout = "regular"', 'wall_layout = "random"'))
    from comparison.bb.walllaw import wall_points

    with pytest.raises(ParameterError) as info:
        wall_points([comparison_run, other])
    assert "one wall build" in str(info.value) and "\n" not in str(info.value)


def _fake_compare_run(law):
    """compare_run's walls block made from a known law (the shipped run's dump has no spins, which
    the measured dissipation of a frictional run needs): T differs by run, so the fit has a range."""
    import types

    calls = []

    def fake(rf, *a, **k):
        T0 = 2e-3 * (1 + len(calls))
        calls.append(rf)
        walls = {}
        for j, w in enumerate(("bottom", "top")):
            T = T0 * (1 + 0.5 * j)
            u, D, _ = law.values(T, 0.4)
            est = lambda v: {"mean": v, "se": 0.05 * v}  # noqa: E731
            walls[w] = {"first_layer": {"T": est(T), "nu": est(0.56)}, "slip": est(u), "dissipation": est(D),
                        "shear_stress": est(0.4)}
        return types.SimpleNamespace(walls=walls)
    return fake


@pytest.mark.long
def test_calibrate_with_walls_writes_a_law_that_solve_uses_for_that_build_only(tmp_path, comparison_run,
                                                                                  monkeypatch, main_json, capsys):
    """SS runs (synthetic) for the bulk, two copies of the shipped BB run for the walls: model.toml
    gets a [walls] section with the law the points were made from; a scene of the runs' build is
    solved with it, another with Eqs. 11-12."""
    import shutil
    import sys
    from pathlib import Path

    import comparison.bb.compare

    sys.path.insert(0, str(Path(__file__).parent))
    from ss_synthetic import make_runs
    from theory import modelfile
    from theory.model import F0Paper, G0Paper

    law = PowerLawWall(3.0, 0.9, 1.0, 0.8)
    monkeypatch.setattr(comparison.bb.compare, "compare_run", _fake_compare_run(law))
    ss = make_runs(tmp_path / "ss", [0.05, 0.1, 0.2, 0.4], g0=G0Paper(0.587), f0=F0Paper(), seed=3)
    twin = tmp_path / "twin"
    shutil.copytree(comparison_run, twin)
    out = tmp_path / "cal"
    d = main_json(["calibrate", *map(str, ss), "--walls", str(comparison_run), str(twin), "--out", str(out), "--json"])
    assert {"model.toml", "walls.md"} <= {Path(f).name for f in d["files"]}
    spec = modelfile.load(out / "model.toml")
    assert spec.walls.slip_coeff == pytest.approx(3.0, rel=1e-6)
    assert spec.walls.dissipation_exponent == pytest.approx(0.8, rel=1e-5)
    assert spec.walls.build["wall_layout"] == "regular"
    assert spec.walls_fit["runs"] == sorted({comparison_run.name, twin.name})
    scene = tmp_path / "scene.toml"
    scene.write_text((comparison_run / "scene.toml").read_text())
    d = main_json(["solve", str(scene), "--model", str(out / "model.toml"), "--json"])
    assert d["boundary_conditions"]["bottom"]["slip"] == "wall law PowerLawWall"
    other = tmp_path / "other.toml"
    other.write_text(scene.read_text().replace('wall_layout = "regular"', 'wall_layout = "random"'))
    d = main_json(["solve", str(other), "--model", str(out / "model.toml"), "--json"])
    assert d["boundary_conditions"]["bottom"]["slip"] == "Eq. 11"


def test_walls_without_ss_runs_are_refused(comparison_run, shearband, tmp_path):
    r = shearband("calibrate", comparison_run, "--walls", comparison_run, "--out", tmp_path / "cal")
    assert r.returncode == 2 and "--walls" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "cal").exists()
