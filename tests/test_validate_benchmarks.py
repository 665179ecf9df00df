"""The rules of benchmarks/error_vs_runtime.py and benchmarks/stability_matrix.py, on made-up
numbers whose answers are known (the scripts' own runs are long and not part of the tests)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


evr = _load("error_vs_runtime")
stab = _load("stability_matrix")


def _time_rows():
    # s.e. falling as T^(-1/2) from 4 % at T = 10; at T = 40 (2 %) the value is still 3 s.e. away
    rows = []
    for T in (10, 40, 160, 640):
        se = 0.4 * 0.04 * math.sqrt(10 / T) * (1 - 1e-9)
        d = 3 * se if T == 40 else 0.5 * se
        rows.append({"T": T, "wall_s": T / 2, "sp": 0.4, "sp_se": se, "d_sp": d, "d_nu": 0.02 * math.sqrt(10 / T)})
    rows[-1]["d_sp"] = 0.0
    rows[-1]["d_nu"] = 0.0
    return rows


def test_recommended_production_time_is_the_first_that_meets_the_error_and_the_distance():
    dm = {"time": _time_rows(), "long_n_flow": 360}
    lines = evr.recommend(None, dm)
    # 2 %: s.e./(s/p) = 0.04 sqrt(10/T) <= 0.02 first at T = 40, but there it is 3 s.e. from the
    # longest run, so T = 160; 1 %: T = 160
    assert any("2 %" in ln and "T >= 160 " in ln and "360 flowing spheres" in ln for ln in lines), lines
    assert any("1 %" in ln and "T >= 160 " in ln for ln in lines), lines
    # nu within 0.01: 0.02 sqrt(10/T) <= 0.01 first at T = 40
    assert any("nu profile" in ln and "T = 40" in ln for ln in lines), lines


def test_recommended_size_and_stiffness():
    dm = {"size": [{"area": 16.0, "n_flow": 160, "within_2se": False}, {"area": 36.0, "n_flow": 360, "within_2se": True},
                   {"area": 64.0, "n_flow": 640, "within_2se": True}],
          "stiffness": [{"k": 1e3, "within_2se": True, "in_regime": False, "max_overlap": 0.016},
                        {"k": 1e4, "within_2se": True, "in_regime": True, "max_overlap": 0.003},
                        {"k": 1e5, "within_2se": True, "in_regime": True, "max_overlap": 0.001}]}
    lines = evr.recommend(None, dm)
    assert any("36 d^2 (360 spheres" in ln for ln in lines)
    assert any("k = 10000 p d" in ln for ln in lines)     # 1e3 is within 2 s.e. but out of regime


def test_within_two_combined_standard_errors():
    assert evr.within(1.0, 0.3, 1.8, 0.4)          # |0.8| <= 2 * 0.5
    assert not evr.within(1.0, 0.3, 2.01, 0.4)


def test_stability_rows_from_a_dem_extreme_table(tmp_path):
    table = tmp_path / "table.json"
    table.write_text(json.dumps([
        {"case": "base", "stiffness": 1e4, "dt": "t_c/50", "U": 1.0, "H": 10.0, "N": 250, "sp": 0.44, "se": 0.01,
         "gap": 9.8, "overlap": 0.003, "solid": 0.1, "steady": True, "ok": True, "stop": "target_se", "steps": 10,
         "wall": 5.0},
        {"case": "stiffness=1e3", "stiffness": 1e3, "dt": "t_c/50", "U": 1.0, "H": 10.0, "N": 250, "sp": 0.45,
         "se": 0.01, "gap": 9.7, "overlap": 0.02, "solid": 0.1, "steady": True, "ok": False, "stop": "max_time",
         "steps": 10, "wall": 5.0},
        {"case": "U=0.1", "stiffness": 1e4, "dt": "t_c/50", "U": 0.1, "H": 10.0, "N": 250, "sp": 0.36, "se": 0.01,
         "gap": 9.5, "overlap": 0.001, "solid": 0.7, "steady": False, "ok": False, "stop": "max_time", "steps": 10,
         "wall": 5.0}]))
    rows = stab.dem_script_rows(table, run_it=False)
    assert [r["outcome"] for r in rows] == ["finished, in regime", "finished, OUT of regime", "finished, OUT of regime"]
    assert "overlap" in rows[1]["why"] and "crystallised" in rows[2]["why"] and "no steady state" in rows[2]["why"]
    md = stab.markdown(rows + [{"part": "theory", "case": "x", "outcome": "converged"},
                               {"part": "theory", "case": "y", "outcome": "not converged (resolution)"},
                               {"part": "DEM", "case": "z", "outcome": "refused before any run"}])
    assert "Theory: 1 of 2 converged, 0 wrong." in md
    assert "DEM: 1 of 3 runs finished in the regime of the theory, 2 finished outside it, 0 failed; 1 bad inputs" in md


def test_stability_without_a_dem_table_says_how_to_make_it(tmp_path):
    (row,) = stab.dem_script_rows(tmp_path / "none.json", run_it=False)
    assert row["outcome"] == "not run" and "dem_extreme.py --out" in row["why"]
