"""The harness's decisions at segment boundaries, without LAMMPS: a pure function of the
walls.dat rows up to the boundary (what makes a run reproducible), and the control.in it writes."""

from __future__ import annotations

import math

import numpy as np

from dem.control import decide as _decide, phase_at as _phase_at, write_control as _write_control
from theory.scene import DemSettings, Scene

DT_ROW = 0.05          # time between walls.dat rows
STEPS_PER_ROW = 150


def _series(n, sp, gap=None):
    t = (np.arange(n) + 0.5) * DT_ROW
    return {"t": t, "step": (np.arange(n) + 1) * STEPS_PER_ROW, "s_over_p": np.asarray(sp, float),
            "gap": np.full(n, 10.0) if gap is None else np.asarray(gap, float)}


def test_steady_decision_ignores_rows_after_the_boundary():
    rng = np.random.default_rng(1)
    n = 1200  # 60 time units
    t = (np.arange(n) + 0.5) * DT_ROW
    # s/p relaxes for 20 time units, then fluctuates about 0.4
    sp = 0.4 + 0.3 * np.exp(-t / 4.0) + 0.01 * rng.standard_normal(n)
    ser = _series(n, sp)
    first = {"shear": (0, 0.0)}
    window = 5.0
    dem = DemSettings().validate()
    step_at = lambda time: int(round(time / DT_ROW)) * STEPS_PER_ROW  # noqa: E731
    early = _decide(ser, step_at(12.0), "shear", first, window, dem, 0, 0)
    assert early["steady"] == 0
    # the same boundary with the later rows cut off decides the same: only rows up to it count
    cut = {k: v[: step_at(12.0) // STEPS_PER_ROW] for k, v in ser.items()}
    assert _decide(cut, step_at(12.0), "shear", first, window, dem, 0, 0) == early
    late = _decide(ser, step_at(60.0), "shear", first, window, dem, 0, 0)
    assert late["steady"] == 1 and late["t_steady_window"] >= 10.0  # not in the relaxation
    # outside the shear phase there is nothing to decide about steadiness
    assert _decide(ser, step_at(60.0), "prep", first, window, dem, 0, 0)["steady"] == 0


def test_stop_decision_at_the_target_standard_error():
    rng = np.random.default_rng(2)
    n = 4000
    sp = 0.4 + 0.04 * rng.standard_normal(n)  # uncorrelated: se = 0.04 / sqrt(n)
    ser = _series(n, sp)
    first = {"shear": (0, 0.0), "prod": (0, 0.0)}
    # se after all rows: 0.04/sqrt(4000) = 6.3e-4 = 0.16 % of 0.4; after 400 rows 0.5 %
    dem = DemSettings(target_se=0.003).validate()
    step = lambda rows: rows * STEPS_PER_ROW  # noqa: E731
    a = _decide(ser, step(400), "prod", first, 5.0, dem, 1, 0)
    b = _decide(ser, step(4000), "prod", first, 5.0, dem, 1, 0)
    assert a["stop"] == 0 and b["stop"] == 1
    assert math.isclose(b["sp"], sp.mean()) and b["se"] <= 0.003 * 0.4
    # too short a production never stops, whatever its error
    tiny_noise = _series(100, 0.4 + 1e-6 * rng.standard_normal(100))
    assert _decide(tiny_noise, step(100), "prod", first, 5.0, dem, 1, 0)["stop"] == 0


def test_phase_of_a_segment_is_that_of_the_mark_before_its_end():
    marks = [("prep", 0, 0.0), ("shear", 3000, 10.0), ("prod", 9000, 30.0), ("prod", 12000, 40.0), ("done", 15000, 50.0)]
    # a mark at step S opens the segment after S: the segment ending at S is of the phase before
    assert [_phase_at(marks, s, "prep") for s in (3000, 6000, 9000, 12000, 15000)] == \
        ["prep", "shear", "shear", "prod", "prod"]


def test_control_file_is_stamped_with_the_step(tmp_path):
    _write_control(tmp_path, 1, 0, 123000)
    lines = (tmp_path / "control.in").read_text().splitlines()
    assert "variable steady equal 1" in lines and "variable stop equal 0" in lines
    assert "variable control_step equal 123000" in lines
    assert not (tmp_path / "control.in.tmp").exists()


def test_windows_and_preparation_grow_with_the_gap():
    """H <= 10 keeps the windows of max(5, 5/U) and 10 time units of preparation; a thick layer
    gets half a gap-strain per window (gap = H pi/(6 x 0.6), by hand) and the preparation its
    top wall needs to land and settle (at H = 40: landed at t = 35, settled at t = 70)."""
    from dem.deck import prep_time
    from dem.control import steady_window as _window

    assert _window(1.0, 10.0) == 5.0 and _window(0.5, 10.0) == 10.0 and _window(5.0, 10.0) == 5.0
    gap50 = 50 * math.pi / 3.6
    assert math.isclose(_window(1.0, 50.0), 0.5 * gap50)
    assert math.isclose(_window(2.0, 40.0), 0.25 * 40 * math.pi / 3.6)
    assert _window(0.0, 40.0) == 5.0
    assert prep_time(5.0) == prep_time(10.0) == 10.0
    assert prep_time(40.0) == 70.0 and prep_time(20.0) == 30.0



def test_the_plane_shear_policy_decides_as_the_pure_function():
    """dem/cases.py gives case BB the plane-shear policy; its decisions from walls.dat rows are
    those of dem.control.decide on the series it derives (s/p = (Fbot_x - Ftop_x) / 2A)."""
    from dem.cases import case_of
    from dem.control import steady_window, wall_series
    from dem.deck import plan
    from dem.runfolder import WALLS_COLUMNS
    from dem.summary import plane_shear_summary

    scene = Scene.from_mapping({"case": "BB", "U": 1.0, "H": 5.0, "psi": "pi/4",
                                "dem": {"wall_area": 25.0, "wall_layout": "regular"}})
    p = plan(scene)
    case = case_of(scene)
    assert case.summarise is plane_shear_summary
    policy = case.policy(scene, p)
    rng = np.random.default_rng(3)
    n = 1200
    rows = np.zeros((n, len(WALLS_COLUMNS)))
    rows[:, 0] = (np.arange(n) + 1) * STEPS_PER_ROW
    rows[:, 1] = (np.arange(n) + 0.5) * DT_ROW
    rows[:, 2] = 6.0 + 0.01 * rng.standard_normal(n)
    rows[:, 3] = -0.4 * p.wall_area + rng.standard_normal(n)        # Ftop_x
    rows[:, 6] = 0.4 * p.wall_area + rng.standard_normal(n)         # Fbot_x
    ser = policy.series(rows)
    np.testing.assert_allclose(ser["s_over_p"], (rows[:, 6] - rows[:, 3]) / (2 * p.wall_area), rtol=1e-15)
    first = {"shear": (0, 0.0)}
    window = steady_window(scene.U, scene.H)
    ref = wall_series({c: rows[:, k] for k, c in enumerate(WALLS_COLUMNS)}, p.wall_area)
    for S in (rows[199, 0], rows[599, 0], rows[-1, 0]):
        got = policy.decide(ser, int(S), "shear", first, 0, 0)
        want = _decide(ref, int(S), "shear", first, window, p.dem, 0, 0)
        want.pop("scan_from")
        assert got == want
