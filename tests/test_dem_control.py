"""The harness's decisions at segment boundaries, without LAMMPS: a pure function of the
walls.dat rows up to the boundary (what makes a run reproducible), and the control.in it writes."""

from __future__ import annotations

import math

import numpy as np

from dem.bb.policy import decide as _decide
from dem.control import phase_at as _phase_at, write_control as _write_control
from theory.kit.scene import DemSettings, Scene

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
    from dem.bb.deck import prep_time
    from dem.bb.policy import steady_window as _window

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
    from dem.bb.policy import steady_window, wall_series
    from dem.bb.deck import plan
    from dem.runfolder import WALLS_COLUMNS
    from dem.bb.summary import plane_shear_summary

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


# ---------------------------------------------------------------------------- resume: the cut, the tidy-up
WALLS_HEAD = "# Time-averaged data for fix walls_out\n# step time gap\n"


def test_a_resumed_table_is_tidied_to_the_uninterrupted_one(tmp_path):
    """A table cut back to its restart's step, then appended to by the resumed run (its own
    header, and a fix ave/time of Nrepeat 1 writes the restart's row again at its set-up), is
    tidied to what the uninterrupted run wrote: the first of each step, one header."""
    from dem.runfolder import tidy_table, truncate_table

    whole = WALLS_HEAD + "".join(f"{s} {s / 1000:.3f} 5.0\n" for s in (150, 300, 450, 600))
    t = tmp_path / "diag.dat"
    t.write_text(whole + "750 0.7")  # killed while writing a row past the restart
    truncate_table(t, 450)
    assert t.read_text() == WALLS_HEAD + "150 0.150 5.0\n300 0.300 5.0\n450 0.450 5.0\n"
    with t.open("a") as fh:  # the resumed run
        fh.write(WALLS_HEAD + "450 0.450 5.0\n600 0.600 5.0\n")
    tidy_table(t)
    assert t.read_text() == whole
    # chunks.dat: blocks of a head line and rows that start with a space
    block = lambda s: f"{s} 2 10\n  1 0.1 4 0.5 0.1\n  2 0.3 6 0.7 0.2\n"  # noqa: E731
    head = "# Chunk-averaged data\n# Timestep Number-of-chunks Total-count\n# Chunk Coord1 Ncount density/number vx\n"
    c = tmp_path / "chunks.dat"
    c.write_text(head + block(6000) + block(12000) + head + block(12000) + block(18000))
    tidy_table(c)
    assert c.read_text() == head + block(6000) + block(12000) + block(18000)
    truncate_table(c, 12000)
    assert c.read_text() == head + block(6000) + block(12000)
    c.write_text(head + head + block(6000))  # resumed where production, and the table, began
    tidy_table(c)
    assert c.read_text() == head + block(6000)


def test_the_cut_keeps_marks_and_the_restarts_frame_as_they_are(tmp_path):
    """Phase marks before the restart's step are kept byte for byte (not re-formatted); the dump
    frame at the restart's step stays when the restart is of production (its resumed run does not
    write it again) and goes otherwise (production starts there after the restart)."""
    from dem.runfolder import truncate_dump, truncate_phases, truncate_restarts

    marks = ("SHEARBAND phase prep step 0 time 0\nSHEARBAND phase shear step 3000 time 1.0000000000000000208\n"
             "SHEARBAND phase prod step 9000 time 3.0000000000000000624\n")
    ph = tmp_path / "phases.txt"
    ph.write_text(marks + "SHEARBAND done step 12000 time 4.0\n")
    truncate_phases(ph, 12000)
    assert ph.read_text() == marks
    truncate_phases(ph, 9000)
    assert ph.read_text() == "".join(marks.splitlines(keepends=True)[:2])
    frame = lambda s: f"ITEM: TIMESTEP\n{s}\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id x\n1 0.5\n"  # noqa: E731
    d = tmp_path / "production.dump"
    d.write_text(frame(6000) + frame(9000) + frame(12000))
    truncate_dump(d, 9000, keep_last=True)
    assert d.read_text() == frame(6000) + frame(9000)
    truncate_dump(d, 9000, keep_last=False)
    assert d.read_text() == frame(6000)
    (tmp_path / "restart").mkdir()
    index = "".join(f"SHEARBAND restart {s} prod pyy_restart=1.0\n" for s in (3000, 6000, 9000))
    (tmp_path / "restart" / "index.txt").write_text(index)
    for s in (6000, 9000):
        (tmp_path / "restart" / f"step.{s}.restart").write_text("x")
    truncate_restarts(tmp_path, 6000)
    assert (tmp_path / "restart" / "index.txt").read_text() == "".join(index.splitlines(keepends=True)[:2])
    assert sorted(p.name for p in (tmp_path / "restart").glob("*.restart")) == ["step.6000.restart"]
    from dem.runfolder import RunFolder

    (r,) = RunFolder(tmp_path).restarts()
    assert (r.step, r.phase, r.carry) == (6000, "prod", {"pyy_restart": "1.0"})


def test_production_resumes_off_the_frames_and_marks_the_chunk_block_it_loses():
    """Production resumes from a restart between two frames (every n_dump steps, two segments):
    from one at a frame the trajectory differs in the last digit (dem.bb.deck.resumable); there
    chunks.dat loses the block across the restart (fix ave/chunk's partial sums are not in a
    restart file), and the harness marks it.  Shear and preparation resume from any."""
    from dem.bb.deck import plan, resumable, resume_gaps

    p = plan(Scene.from_mapping({"case": "BB", "U": 1.0, "H": 5.0, "psi": "pi/4",
                                 "dem": {"wall_area": 25.0, "wall_layout": "regular"}}))
    assert p.n_dump == 2 * p.n_seg
    assert resumable(p, 23 * p.n_seg, "prod") and not resumable(p, 22 * p.n_seg, "prod")
    assert resumable(p, 22 * p.n_seg, "shear") and resumable(p, 4 * p.n_seg, "prep")
    assert resume_gaps(p, 23 * p.n_seg, "prod") == ("chunks.dat",)
    assert resume_gaps(p, 22 * p.n_seg, "prod") == () == resume_gaps(p, 23 * p.n_seg, "shear")


def test_deck_into_another_scenes_run_is_refused(tmp_path):
    """`dem deck --exact-out` into the folder of another scene's run: one line, exit code 2,
    nothing written (a deck over it would make that scene's next `dem run` start afresh)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    other = Scene.from_mapping({"case": "BB", "name": "other", "U": 0.5, "H": 5.0, "psi": "pi/4",
                                "dem": {"wall_area": 16.0}})
    run = tmp_path / "run"
    run.mkdir()
    files = {"scene.toml": other.to_toml(), "deck.in": "# the other scene's deck\n", "walls.data": "walls\n",
             "walls.json": "{}\n", "summary.json": json.dumps({"complete": True, "scene_hash": other.hash})}
    for name, text in files.items():
        (run / name).write_text(text)
    root = Path(__file__).resolve().parents[1]
    deck = [sys.executable, "-m", "comparison.cli.main", "dem", "deck", "--case", "BB", "--U", "1.0", "--H", "5",
            "--wall-area", "16", "--out", str(run), "--exact-out"]
    r = subprocess.run(deck, cwd=root, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "another scene" in lines[0] and "other" in lines[0], r.stderr
    assert {p.name: p.read_text() for p in run.iterdir()} == files
    # the scene's own folder, or one with only another scene's deck (no run), takes the deck
    (run / "summary.json").unlink()
    r = subprocess.run(deck, cwd=root, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert Scene.load(run / "scene.toml").U == 1.0
