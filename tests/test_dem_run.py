"""Tiny plane-shear runs: pressure on both walls, run-folder contract, resume after a kill,
LAMMPS failures, incomplete folders."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dem
from dem import RunFolder, run
from theory.kit.errors import LammpsError
from dem.process import alive as _alive
from dem.runfolder import WALLS_COLUMNS, read_table
from helpers import cli, kill_tree, tiny
from theory.kit.scene import Scene

pytestmark = pytest.mark.dem

ROOT = Path(__file__).resolve().parents[1]
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    scene = tiny()
    summary = run(scene, out, np=2, progress=False)
    return scene, out / f"tiny-{scene.short_hash}", summary


def test_pressure_on_both_walls_is_p(tiny_run):
    _, folder, s = tiny_run
    for wall in ("top", "bottom"):
        m, se = s["pressure_measured"][wall]["mean"], s["pressure_measured"][wall]["se"]
        assert 0 < se < 0.1
        assert abs(m - 1.0) < 3 * se, (wall, m, se)
    # the stress ratio of a dense frictional flow (order 0.3 - 0.6) and a gap of H nu_s-ish spheres
    assert 0.2 < s["stress_ratio"]["mean"] < 0.8
    assert s["gap"]["mean"] == pytest.approx(s["gap"]["y_wall_top"] - s["gap"]["y_wall_bottom"])
    assert 5 * (math.pi / 6) / 0.64 < s["gap"]["mean"] < 5 * (math.pi / 6) / 0.4 + 1.0


def test_run_folder_contract(tiny_run):
    scene, folder, s = tiny_run
    rf = RunFolder(folder)
    assert rf.complete and rf.summary == s and rf.scene.hash == scene.hash
    for key in ("complete", "stress_ratio", "pressure_measured", "gap", "t_steady", "t_production", "n_flow", "n_wall",
                "wall_area", "steps", "wall_time_s", "dt", "stop_reason", "timestep_between_frames", "scene",
                "scene_hash", "versions"):
        assert key in s, key
    assert s["stop_reason"] in ("target_se", "max_time")
    assert s["versions"]["lammps"].startswith("LAMMPS (22 Jul 2025")
    assert s["regime"]["escaped_none"] and s["regime"]["overlap_ok"]
    n_atoms = s["n_flow"] + s["n_wall"]
    for name in ("deck.in", "log.lammps", "walls.dat", "production.dump", "contacts.dump", "chunks.dat", "scene.toml"):
        assert (folder / name).exists(), name
    assert list((folder / "restart").glob("*.restart"))
    # walls.dat: header names the columns; steps strictly increasing
    header = [ln for ln in (folder / "walls.dat").read_text().splitlines() if ln.startswith("# step")][0]
    assert header.split()[1:] == WALLS_COLUMNS
    w = read_table(folder / "walls.dat", WALLS_COLUMNS)
    assert np.all(np.diff(w[:, 0]) > 0)
    # production.dump: fixed count, sorted ids, full precision, frames every timestep_between_frames
    frames = _dump_frames(folder / "production.dump")
    steps = [f[0] for f in frames]
    assert len(frames) >= 5
    assert set(np.diff(steps)) == {s["timestep_between_frames"]}
    # (RUNFOLDER.md: the spins too where a contact has friction, as here, mu = 0.5)
    spins = ["omegax", "omegay", "omegaz"] if scene.mu else []
    for step, cols, rows in frames:
        assert cols == ["id", "type", "radius", "mass", "x", "y", "z", "vx", "vy", "vz"] + spins
        assert len(rows) == n_atoms
        ids = [int(r[0]) for r in rows]
        assert ids == sorted(ids)
    assert len(frames[0][2][0][4].rstrip("0")) > 10  # %20.15g, not %g
    # contacts.dump at the same timesteps
    cframes = _dump_frames(folder / "contacts.dump")
    assert [f[0] for f in cframes] == steps


def test_contact_columns_mean_what_runfolder_says(tiny_run):
    """Normal force along the branch, tangential across it, and the contacts on the bottom wall
    carry the load p A (on average over frames)."""
    _, folder, s = tiny_run
    nb = s["n_wall_bottom"]
    loads = []
    for step, cols, rows in _dump_frames(folder / "contacts.dump"):
        assert cols == ["id1", "id2", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z", "bx", "by", "bz"]
        a = np.array(rows, dtype=float)
        ids, fn, ft, b = a[:, :2].astype(int), a[:, 2:5], a[:, 5:8], a[:, 8:11]
        r = np.linalg.norm(b, axis=1)
        assert np.all(r <= 1.0 + 1e-12)  # touching pairs only
        nhat = b / r[:, None]
        fnn = np.einsum("ij,ij->i", fn, nhat)
        assert np.allclose(fn, fnn[:, None] * nhat, atol=1e-9 * max(1, np.abs(fn).max()))
        f = fn + ft
        on_bottom = (ids[:, 0] <= nb) * f[:, 1] - (ids[:, 1] <= nb) * f[:, 1]
        loads.append(on_bottom.sum() / s["wall_area"])
    loads = np.array(loads)
    assert abs(loads.mean() + 1.0) < 3 * loads.std(ddof=1) / math.sqrt(len(loads)) + 0.05


def test_tangential_column_is_across_the_branch(tiny_run):
    """ft (pair granular's svector[0..2]) is perpendicular to the branch in every frame.  It was
    not, intermittently, in the first production frame (written at the setup of a run, where
    LAMMPS does not rotate the history) for a contact whose history write_restart had mixed up:
    see test_contact_history_survives_segment_boundaries."""
    _, folder, s = tiny_run
    for step, cols, rows in _dump_frames(folder / "contacts.dump"):
        a = np.array(rows, dtype=float)
        ft, b = a[:, 5:8], a[:, 8:11]
        nhat = b / np.linalg.norm(b, axis=1)[:, None]
        assert np.allclose(np.einsum("ij,ij->i", ft, nhat), 0, atol=1e-9 * max(1, np.abs(ft).max())), step


def history_drops_across_a_boundary(folder: Path, scene: Scene, edit=lambda text: text) -> tuple[int, list[int]]:
    """Run a scene's deck by hand (2 ranks) with the contacts dumped at every step from 4 steps
    before to 4 after the end of the second shear segment; return the number of contacts whose
    tangential force halves across that boundary, and the same count for each step inside the
    segments around it."""
    p = dem.plan(scene)
    seg = p.n_seg * p.dt
    t_prep, t_shear = 3.0, 3.0
    boundary = (math.ceil(t_prep / seg - 1e-9) + 2) * p.n_seg
    deck = dem.write_deck(scene, folder, exact=True)
    fine = (f"compute         fine_ids all property/local patom1 patom2 cutoff radius\n"
            f"compute         fine_f all pair/local p1 p2 p3 cutoff radius\n"
            f"variable        fine equal stride2(0,1000000000,1000000000,{boundary - 4},{boundary + 4},1)\n"
            f"dump            fine all local 1 fine.dump c_fine_ids[1] c_fine_ids[2] c_fine_f[1] c_fine_f[2] c_fine_f[3]\n"
            f"dump_modify     fine every v_fine format float %20.15g\n")
    text = edit(deck.read_text()).replace("timestep        ${dt}\n", "timestep        ${dt}\n" + fine, 1)
    deck.write_text(text)
    cmd = [str(Path(sys.executable).parent / "mpirun"), "-np", "2", str(Path(sys.executable).parent / "lmp"),
           "-in", "deck.in", "-var", "t_prep", str(t_prep), "-var", "t_shear", str(t_shear), "-var", "t_prod", "1"]
    r = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
    frames = {step: {(min(int(x[0]), int(x[1])), max(int(x[0]), int(x[1]))): math.dist((0, 0, 0), map(float, x[2:5]))
                     for x in rows} for step, _, rows in _dump_frames(folder / "fine.dump")}
    assert sorted(frames) == list(range(boundary - 4, boundary + 5))

    def halved(s0):
        a, b = frames[s0], frames[s0 + 1]
        return sum(1 for k, f in a.items() if f > 0.1 and k in b and b[k] < 0.5 * f)

    return halved(boundary), [halved(s0) for s0 in range(boundary - 4, boundary + 4) if s0 != boundary]


def test_contact_history_survives_segment_boundaries(tmp_path):
    """Each segment is a LAMMPS run; between runs the tangential (spring) history of every
    contact must be kept.  write_restart between runs does not keep it: it re-wraps the atoms and
    moves them between processors without rebuilding the neighbor lists, then stores the history
    from the stale lists, so at the next run 10-20 % of the contacts (those across a processor or
    periodic boundary) lose their tangential force or get another contact's.  The deck writes its
    restart files with the restart command instead (on a step where the lists are rebuilt): a
    boundary then looks like any other step."""
    at_boundary, inside = history_drops_across_a_boundary(tmp_path, tiny("history"))
    assert at_boundary <= max(1, max(inside)), (at_boundary, inside)


@pytest.mark.long
def test_two_runs_of_a_scene_are_identical(tiny_run, tmp_path):
    """The handshake is deterministic: LAMMPS waits at each segment boundary for the harness's
    decision, taken from the rows up to that step, so the same scene on the same number of ranks
    gives the same run, to the last digit, however the two runs were timed."""
    scene, folder, s = tiny_run
    s2 = run(scene, tmp_path, np=2, progress=False)
    folder2 = tmp_path / folder.name
    for name in ("walls.dat", "diag.dat", "phases.txt", "chunks.dat"):
        assert (folder2 / name).read_bytes() == (folder / name).read_bytes(), name
    assert s2["steps"] == s["steps"] and s2["t_steady"] == s["t_steady"]
    assert s2["stress_ratio"] == s["stress_ratio"] and s2["stop_reason"] == s["stop_reason"]
    # the decisions were taken at segment boundaries, and LAMMPS acted on them there
    state = json.loads((folder2 / "state.json").read_text())
    assert state["steady_decided_step"] == s["step_production_begin"]


def _run_by_hand(folder: Path, np: int, t_prod: int) -> None:
    """``mpirun -np NP lmp -in deck.in`` in ``folder`` (one time unit of preparation and of
    shear, ``t_prod`` of production), which must end well."""
    bin_ = Path(sys.executable).parent
    cmd = [str(bin_ / "mpirun"), "-np", str(np), str(bin_ / "lmp"),
           "-in", "deck.in", "-var", "t_prep", "1", "-var", "t_shear", "1", "-var", "t_prod", str(t_prod)]
    r = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]


def test_deck_runs_by_hand_without_the_harness(tmp_path):
    """`mpirun -np 2 lmp -in deck.in` (control = 0) never waits for a control.in."""
    scene = tiny("byhand")
    folder = dem.write_deck(scene, tmp_path).parent
    _run_by_hand(folder, np=2, t_prod=2)
    assert not (folder / "control.in").exists()
    events = [ln.split()[1:3] for ln in (folder / "phases.txt").read_text().splitlines()]
    assert [e[0] if e[0] == "done" else e[1] for e in events] == ["prep", "shear", "prod", "done"]
    # LAMMPS echoes the commands it runs to the log: the wait loop was never entered
    assert "include         control.in" not in (folder / "log.lammps").read_text()


@pytest.mark.resume
def test_resume_after_kill_matches_uninterrupted(tiny_run, tmp_path):
    _, _, ref = tiny_run
    scene = tiny()
    code = ("import sys; sys.path.insert(0, %r); from tests.helpers import tiny; from dem import run; "
            "run(tiny(), %r, np=2, progress=False)" % (str(ROOT), str(tmp_path)))
    t_launch = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, start_new_session=True)
    folder = tmp_path / f"tiny-{scene.short_hash}"
    index = folder / "restart" / "index.txt"
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if index.exists() and sum(" prod" in ln for ln in index.read_text().splitlines()) >= 3:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the run never reached production")
        state = json.loads((folder / "state.json").read_text())
    finally:
        pids = kill_tree(proc)  # the harness and every LAMMPS process it started
    t_kill = time.monotonic()
    killed = json.loads((folder / "state.json").read_text())["wall_time_s"]  # as the resumed run reads it
    time.sleep(0.5)
    assert not _alive(pids) and not _alive(state["lammps_pids"])
    assert not RunFolder(folder).complete
    t_resume = time.monotonic()
    s = run(scene, tmp_path, np=2, progress=False)
    t_resume = time.monotonic() - t_resume
    assert s["resumed"] == 1 and RunFolder(folder).complete
    # wall_time_s counts the killed part: state.json carries the time spent at every segment
    # boundary, and the resumed run adds its own
    assert 0.0 < killed <= t_kill - t_launch
    assert killed < s["wall_time_s"] <= killed + t_resume
    # the stitched outputs look like one run: rows and frames strictly increasing, evenly spaced,
    # one header; the phase marks up to production are the uninterrupted run's, none repeated
    w = read_table(folder / "walls.dat", WALLS_COLUMNS)
    assert np.all(np.diff(w[:, 0]) > 0) and len(set(np.diff(w[:, 0]))) == 1
    for name in ("walls.dat", "diag.dat", "chunks.dat"):
        text = (folder / name).read_text()
        assert text.count("# Time-averaged") + text.count("# Chunk-averaged") == 1, name
    marks = (folder / "phases.txt").read_text().splitlines()
    assert marks[:3] == (tiny_run[1] / "phases.txt").read_text().splitlines()[:3] and marks[3].startswith("SHEARBAND done")
    # up to the restart it resumed from the rows are the same to the last digit (the handshake
    # is deterministic), and for 1500 steps after it they differ by round-off at most (on two
    # ranks LAMMPS may sum the forces in another order after a restart, and that difference
    # grows by about 10 per 1000 steps, from 1e-14; tests/test_dem_resume.py checks that one
    # rank gives the same files to the last byte).  A lost or stale piece of state (a
    # contact's tangential spring, the wall's velocity) would change the wall forces by order 1.
    resumed_at = int(re.search(r"read_restart\s+restart/step\.(\d+)\.restart", (folder / "log.lammps").read_text())[1])
    wr = read_table(tiny_run[1] / "walls.dat", WALLS_COLUMNS)
    before = w[:, 0] <= resumed_at
    assert np.array_equal(w[before], wr[: before.sum()])
    after = (w[:, 0] > resumed_at) & (w[:, 0] <= resumed_at + 1500)
    ref_rows = {int(r[0]): r for r in wr}
    diff = np.array([np.abs(r[1:] - ref_rows[int(r[0])][1:]).max() for r in w[after]])
    assert len(diff) == 10 and diff.max() < 1e-8, diff
    steps = [f[0] for f in _dump_frames(folder / "production.dump")]
    assert len(set(np.diff(steps))) == 1
    assert [f[0] for f in _dump_frames(folder / "contacts.dump")] == steps
    # statistically the same results as the uninterrupted run, for the quantities whose standard
    # errors are honest: s/p and the wall pressures (benchmarks/se_calibration.py: on this scene
    # two productions of 30 never differed by 3 combined errors in 4950 pairs)
    assert s["stress_ratio"]["se_reliable"] and ref["stress_ratio"]["se_reliable"]
    d = abs(s["stress_ratio"]["mean"] - ref["stress_ratio"]["mean"])
    assert d < 3 * math.hypot(s["stress_ratio"]["se"], ref["stress_ratio"]["se"])
    for wall in ("top", "bottom"):
        a, b = s["pressure_measured"][wall], ref["pressure_measured"][wall]
        assert abs(a["mean"] - b["mean"]) < 3 * math.hypot(a["se"], b["se"])


def test_a_copied_deck_runs_beyond_its_first_segment(tmp_path):
    """deck.in and walls.data copied into a folder of their own run by hand to the end: the deck
    makes its restart folder (without one LAMMPS stopped at the first restart file)."""
    import shutil

    written = dem.write_deck(tiny("copied"), tmp_path / "written").parent
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("deck.in", "walls.data"):
        shutil.copy(written / name, copy / name)
    _run_by_hand(copy, np=1, t_prod=1)
    events = [ln.split()[1:3] for ln in (copy / "phases.txt").read_text().splitlines()]
    assert [e[0] if e[0] == "done" else e[1] for e in events] == ["prep", "shear", "prod", "done"]
    assert len(list((copy / "restart").glob("step.*.restart"))) >= 3


def test_lammps_failure_raises_with_return_code_and_log_tail(tmp_path, monkeypatch):
    real = dem.bb.deck.render_deck
    monkeypatch.setattr(dem.bb.deck, "render_deck", lambda p: real(p).replace("run             ${n_seg}",
                                                                           "no_such_command 1", 1))
    with pytest.raises(LammpsError) as err:
        run(tiny("broken"), tmp_path, np=1, progress=False)
    assert err.value.returncode != 0
    assert "no_such_command" in err.value.log_tail
    assert "return code" in str(err.value)
    assert not RunFolder(tmp_path / f"broken-{tiny('broken').short_hash}").complete


def test_incomplete_folders_are_not_finished(tiny_run, tmp_path):
    scene, folder, s = tiny_run
    empty = tmp_path / "empty"
    empty.mkdir()
    assert not RunFolder(empty).complete
    with pytest.raises(dem.RunFolderError):
        RunFolder(empty).summary
    # a summary that is not complete, or that belongs to another scene, does not count
    (empty / "scene.toml").write_text(scene.to_toml())
    (empty / "summary.json").write_text(json.dumps({**s, "complete": False}))
    assert not RunFolder(empty).complete
    (empty / "summary.json").write_text(json.dumps({**s, "scene_hash": "0" * 64}))
    assert not RunFolder(empty).complete
    (empty / "summary.json").write_text(json.dumps(s)[:-20])  # cut short
    assert not RunFolder(empty).complete
    (empty / "summary.json").write_text(json.dumps(s))
    assert RunFolder(empty).complete


def _dump_frames(path: Path):
    """(timestep, column names, rows) of each frame of a LAMMPS dump (custom or local)."""
    frames = []
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        assert lines[i].startswith("ITEM: TIMESTEP")
        step = int(lines[i + 1])
        n = int(lines[i + 3])
        j = i + 4
        while not lines[j].startswith(("ITEM: ATOMS", "ITEM: ENTRIES")):
            j += 1
        cols = lines[j].split()[2:]
        rows = [ln.split() for ln in lines[j + 1:j + 1 + n]]
        frames.append((step, cols, rows))
        i = j + 1 + n
    return frames


def test_summarise_writes_the_run_s_own_summary_again(tiny_run, tmp_path):
    """``dem summarise`` recomputes summary.json from the folder's files: on a finished run it is
    the summary the run wrote (the same JSON, key for key), and the run's files are untouched;
    a folder that holds no finished run is refused in one line, exit 2."""
    import shutil

    _, folder, s = tiny_run
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    (copy / "summary.json").write_text(json.dumps({**s, "stress_ratio": {"mean": 0.0, "se": 0.0}}))
    before = {f.name: f.read_bytes() for f in copy.iterdir() if f.is_file() and f.name != "summary.json"}
    r = cli("dem", "summarise", copy)
    assert r.returncode == 0, r.stderr
    again = json.loads((copy / "summary.json").read_text())
    assert json.dumps(again, sort_keys=True) == json.dumps(s, sort_keys=True)
    assert {f.name: f.read_bytes() for f in copy.iterdir() if f.is_file() and f.name != "summary.json"} == before
    (tmp_path / "empty").mkdir()
    r = cli("dem", "summarise", tmp_path / "empty")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "summary.json" in r.stderr
