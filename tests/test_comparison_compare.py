"""The comparison with the theory, against a stand-in solution with answers known by hand,
and the compare / calibrate commands on the short real run."""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("MDAnalysis")

from comparison.bb.compare import compare, markdown_table
from comparison.measure.extract import extract_run
from comparison.cli.main import main
from dem.runfolder import RunFolder
from theory.kit.errors import ParameterError

RUN = Path(__file__).parent / "data" / "comparison" / "run"


class StandIn:
    """A theory solution with profiles given as functions of y (theory frame)."""

    def __init__(self, thickness, stress_ratio, U, nu, u, T, converged=True):
        self.thickness, self.stress_ratio, self.U = thickness, stress_ratio, U
        self._f = {"nu": nu, "u": u, "T": T}
        self.converged = converged
        self.status = "converged" if converged else "max_iterations"
        self.y = np.linspace(0, thickness, 11)

    def profile(self, y):
        y = np.asarray(y, dtype=float)
        return {k: f(y) for k, f in self._f.items()}


@pytest.fixture(scope="module")
def prof():
    return extract_run(RUN, bin_width=0.25)


@pytest.fixture(scope="module")
def rf():
    return RunFolder.open(RUN)


def _dem_as_functions(prof, y0, U):
    """Stand-in profiles that interpolate the DEM's own, so every distance must vanish."""
    ok = prof.nu > 0
    yt = prof.y[ok] - y0
    return (lambda y: np.interp(y, yt, prof.nu[ok]), lambda y: np.interp(y, yt, prof.u[ok]),
            lambda y: np.interp(y, yt, prof.T[ok]))


def test_identical_profiles_give_zero_distance(prof, rf):
    yb, yt = rf.y_walls
    y0 = yb + 0.5
    delta = (yt - yb) - 1.0                       # centre-plane gap less one diameter
    nu, u, T = _dem_as_functions(prof, y0, 2.0)
    sol = StandIn(delta, 0.47504480526457, 2.0, nu, u, T)
    c = compare(prof, sol, y_wall_bottom=yb, y_wall_top=yt, U=2.0, stress_ratio=rf.stress_ratio())
    d = {r["quantity"]: r for r in c.rows}
    assert d["s/p"]["distance"] == pytest.approx(0.0, abs=1e-14)
    assert d["delta/d"]["distance"] == pytest.approx(0.0, abs=1e-14)
    for q in ("nu (core)", "u/U (core)", "T^1/2 (core)"):
        assert d[q]["distance"] == pytest.approx(0.0, abs=1e-12)
        assert d[q]["verdict"] == "pass"
    assert c.dem["core_bins"] > 5
    assert c.ok


def test_distances_by_hand(prof, rf):
    yb, yt = rf.y_walls
    delta_dem = (yt - yb) - 1.0
    # theory: delta 10 percent larger, s/p = 0.5, nu 0.02 above the DEM's everywhere, T 21 percent
    # larger (T^1/2 10 percent), u/U 0.03 lower
    nu, u, T = _dem_as_functions(prof, yb + 0.5, 2.0)
    sol = StandIn(delta_dem * 1.1, 0.5, 2.0, lambda y: nu(y) + 0.02, lambda y: u(y) - 0.06,
                  lambda y: T(y) * 1.21)
    c = compare(prof, sol, y_wall_bottom=yb, y_wall_top=yt, U=2.0, stress_ratio=(0.40, 0.01))
    d = {r["quantity"]: r for r in c.rows}
    assert d["s/p"]["distance"] == pytest.approx(0.40 / 0.5 - 1, rel=1e-12)
    assert d["delta/d"]["distance"] == pytest.approx(1 / 1.1 - 1, rel=1e-12)
    assert d["nu (core)"]["distance"] == pytest.approx(0.02, rel=1e-9)
    assert d["u/U (core)"]["distance"] == pytest.approx(0.03, rel=1e-9)
    assert d["T^1/2 (core)"]["distance"] == pytest.approx(abs(1 / 1.1 - 1), rel=1e-9)
    assert d["s/p"]["verdict"] == "fail" and d["nu (core)"]["verdict"] == "pass"
    md = markdown_table([c])
    assert "| s/p |" in md and "fail" in md and md.count("\n") == 2 + 5


def test_an_unconfirmed_error_is_printed_as_a_bound(prof, rf):
    yb, yt = rf.y_walls
    nu, u, T = _dem_as_functions(prof, yb + 0.5, 2.0)
    sol = StandIn((yt - yb) - 1.0, 0.5, 2.0, nu, u, T)
    kw = dict(y_wall_bottom=yb, y_wall_top=yt, U=2.0, stress_ratio=(0.40, 0.01), gap_se=0.0123)
    rows = {r["quantity"]: r for r in compare(prof, sol, **kw, lower_bounds=["delta/d"]).rows}
    assert rows["delta/d"]["dem_se_lower_bound"] and not rows["s/p"]["dem_se_lower_bound"]
    md = markdown_table([compare(prof, sol, **kw, lower_bounds=["delta/d"])])
    assert "| ≥ 0.012 |" in md and "| 0.010 |" in md
    assert "≥" not in markdown_table([compare(prof, sol, **kw)])


def test_compare_run_takes_the_bounds_from_the_summary(prof, comparison_run):
    """summary.json's se_reliable false (here set by hand on a copy of the real run) makes the
    row's error a bound; a summary from before the flag existed leaves the rows as they were."""
    from comparison.bb.compare import compare_run

    run = comparison_run
    summary = json.loads((run / "summary.json").read_text())
    assert "se_reliable" not in summary["gap"]
    plain = {r["quantity"]: r for r in compare_run(run, prof).rows}
    assert not plain["delta/d"]["dem_se_lower_bound"]
    summary["gap"]["se_reliable"] = False
    (run / "summary.json").write_text(json.dumps(summary))
    rows = {r["quantity"]: r for r in compare_run(run, prof).rows}
    assert rows["delta/d"]["dem_se_lower_bound"] and not rows["s/p"]["dem_se_lower_bound"]


def test_wall_offset_moves_the_boundary(prof, rf):
    yb, yt = rf.y_walls
    nu, u, T = _dem_as_functions(prof, yb + 0.5, 2.0)
    sol = StandIn(5.0, 0.5, 2.0, nu, u, T)
    a = compare(prof, sol, y_wall_bottom=yb, y_wall_top=yt, U=2.0, wall_offset=0.5)
    b = compare(prof, sol, y_wall_bottom=yb, y_wall_top=yt, U=2.0, wall_offset=0.0)
    assert b.dem["thickness"] - a.dem["thickness"] == pytest.approx(1.0, rel=1e-12)
    assert a.mapping["theory_y0_in_dem"] == pytest.approx(yb + 0.5)
    assert 0 < a.dem["holdup_outside"] < b.dem["holdup_outside"] + 0.2


def test_unconverged_theory_is_refused(prof, rf):
    yb, yt = rf.y_walls
    sol = StandIn(5.0, 0.5, 2.0, None, None, None, converged=False)
    with pytest.raises(ParameterError, match="did not converge"):
        compare(prof, sol, y_wall_bottom=yb, y_wall_top=yt)


def test_compare_command_writes_table_figures_json(tmp_path, main_json):
    pytest.importorskip("theory.solver")
    js = main_json(["compare", str(RUN), "--out", str(tmp_path), "--json"])
    (run,) = js["runs"]
    assert run["theory"]["status"] == "converged"
    assert {r["quantity"] for r in run["rows"]} >= {"s/p", "delta/d", "nu (core)", "u/U (core)", "T^1/2 (core)"}
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["comparison.json", "comparison.md", "profiles-run.png", "runs.png"]
    md = (tmp_path / "comparison.md").read_text()
    assert "| run | U | quantity |" in md and "Tolerances" in md


def test_calibrate_command(tmp_path, main_json):
    pytest.importorskip("theory.solver")
    js = main_json(["calibrate", str(RUN), "--out", str(tmp_path), "--json"])
    assert set(js["g0"]["params"]) == {"nu_s"} and js["g0"]["se"]["nu_s"] is not None
    assert js["distance_before"] and js["distance_after"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibration.json", "calibration.md", "calibration.png"]


def test_compare_refuses_unfinished_run(tmp_path, capsys):
    rc = main(["compare", str(tmp_path)])
    assert rc == 2
    assert "no summary.json" in capsys.readouterr().err


def test_compare_several_runs_draws_them_against_U(tmp_path, main_json):
    pytest.importorskip("theory.solver")
    import shutil

    b = tmp_path / "runB"
    shutil.copytree(RUN, b)
    scene = (b / "scene.toml").read_text().replace("U = 2.0", "U = 1.5")
    (b / "scene.toml").write_text(scene)
    out = tmp_path / "cmp"
    js = main_json(["compare", str(RUN), str(b), "--out", str(out), "--json"])
    assert [r["name"] for r in js["runs"]] == ["run", "runB"]
    assert [r["U"] for r in js["runs"]] == [2.0, 1.5]
    assert (out / "runs.png").stat().st_size > 1000
    md = (out / "comparison.md").read_text()
    assert "| run | 2 |" in md and "| runB | 1.5 |" in md


def test_a_theorys_error_is_weighed_with_the_dems_in_z(comparison_run):
    import math

    from comparison.bb.compare import compare_run, markdown_table

    plain = compare_run(comparison_run, walls=False)
    assert "z (both errors)" not in markdown_table([plain])
    c = compare_run(comparison_run, walls=False, theory_se={"stress_ratio": 0.01, "thickness": 0.1})
    row = next(r for r in c.rows if r["quantity"] == "s/p")
    want = (row["dem"] - row["theory"]) / math.hypot(row["dem_se"], 0.01)
    assert row["theory_se"] == 0.01 and row["z"] == pytest.approx(want, rel=1e-12)
    assert "z" not in next(r for r in c.rows if r["quantity"] == "nu (core)")
    table = markdown_table([c])
    assert "z (both errors)" in table and f"{want:+.1f}" in table
