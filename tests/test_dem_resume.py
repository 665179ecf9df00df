"""A run killed right after a restart file and resumed leaves the run folder that the run never
interrupted leaves, byte for byte, every file: case BB (the tiny scene) and case SS (200
spheres), each killed at six restart steps in turn (the end of preparation, a step of shear, the
step at which shear was found steady, a step of production at a dump frame, one between two
frames, the last one) and resumed after each kill.

The exceptions are what only the clock decides: the LAMMPS logs (timings; a resumed run keeps
the log of each invocation it continued as log.partK.lammps), and in state.json and
summary.json the wall and CPU times and the count of resumes; the restart files' bytes (the
same files are there, but a binary restart file also holds the bookkeeping of the invocation
that wrote it, larger for a resumed one; that each resumes the same run is what the chain of
kills shows, every resume after the first being from a file a resumed invocation wrote); and
what LAMMPS cannot give: a
production resumed between two dump frames (the harness passes over a restart at a frame,
dem.bb.deck.resumable) loses chunks.dat's block across its restart (fix ave/chunk's partial sums
are not in a restart file), which state.json and summary.json name under tables_resumed.  (SS
passes over a restart at which fix deform's box flip is pending, dem.ss.deck.resumable.)

Opt-in (``-m resume``; .ci/run runs it after the default selection): four DEM runs and twelve
restarts of LAMMPS take about two minutes on one rank.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dem import RunFolder, run
from dem.process import alive
from helpers import kill_tree, tiny
from theory.kit.scene import Scene

pytestmark = [pytest.mark.dem, pytest.mark.resume]

ROOT = Path(__file__).resolve().parents[1]
#: The SS scene: 200 spheres, frictional (the set's tiny SS scene of tests/test_dem_ss.py).
SS = {"case": "SS", "name": "tiny-ss", "mu": 0.5, "I": 0.3,
      "dem": {"n_spheres": 200, "target_se": 0.02, "max_strain": 4.0, "seed": 11}}
#: What only the clock decides (module docstring).
CLOCK_KEYS = ("wall_time_s", "harness_cpu_s", "resumed", "tables_resumed")


def _restarts(folder: Path) -> list[tuple[int, str]]:
    return [(r.step, r.phase) for r in RunFolder(folder).restarts()] if folder.exists() else []


def _index_steps(folder: Path) -> list[tuple[int, str]]:
    """(step, phase) of every restart file the deck indexed, in order."""
    out = []
    for line in (folder / "restart" / "index.txt").read_text().splitlines():
        parts = line.split()
        out.append((int(parts[2]), parts[3]))
    return out


def _kill_steps(folder: Path, n_seg: int, n_dump: int) -> list[int]:
    """Six restart steps of the uninterrupted run in `folder`: the last of preparation, the
    first of shear, the one at which shear was found steady, production's first at a dump frame
    and the one after it (between two frames where a frame comes every second segment), and
    the last."""
    index = _index_steps(folder)
    state = json.loads((folder / "state.json").read_text())
    prep = [s for s, ph in index if ph == "prep"]
    shear = [s for s, ph in index if ph == "shear"]
    prod = [s for s, ph in index if ph == "prod"]
    steady = state["steady_decided_step"]
    frame = next(s for s in prod if s % n_dump == 0)
    steps = [prep[-1], shear[0], steady, frame, frame + n_seg, index[-1][0]]
    assert steps == sorted(set(steps)) and steady == shear[-1], steps
    assert set(steps) <= {s for s, _ in index}, steps
    return steps


def _run_and_kill_after(scene_file: Path, folder: Path, step: int) -> None:
    """`shearband dem run` of the scene into `folder`, killed (SIGKILL, the harness and every
    LAMMPS process) as soon as the deck has indexed the restart file of `step`."""
    cmd = [sys.executable, "-m", "comparison.cli.main", "dem", "run", str(scene_file), "--np", "1", "--out", str(folder),
           "--exact-out", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    index = folder / "restart" / "index.txt"
    mark = f"SHEARBAND restart {step} "
    deadline = time.monotonic() + 300
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            try:
                if mark in index.read_text():
                    break
            except OSError:
                pass
            time.sleep(0.002)
        else:
            pytest.fail(f"the run ended or hung before its restart at step {step}: {proc.stderr.read()[-2000:]}")
    finally:
        pids = kill_tree(proc)
    lammps = json.loads((folder / "state.json").read_text()).get("lammps_pids", [])
    for _ in range(100):  # the ranks are gone before the resume (the harness refuses otherwise)
        if not alive(pids) and not alive(lammps):
            break
        time.sleep(0.05)
    assert not RunFolder(folder).complete


def _files(folder: Path) -> dict[str, Path]:
    return {str(p.relative_to(folder)): p for p in sorted(folder.rglob("*")) if p.is_file()}


def _without_clock(path: Path) -> dict:
    d = json.loads(path.read_text())
    return {k: v for k, v in d.items() if k not in CLOCK_KEYS}


def _first_difference(a: Path, b: Path) -> str:
    la, lb = a.read_bytes().splitlines(), b.read_bytes().splitlines()
    k = next((i for i, (x, y) in enumerate(zip(la, lb)) if x != y), min(len(la), len(lb)))
    show = lambda lines: lines[k][:120] if k < len(lines) else "(end of file)"  # noqa: E731
    return f"line {k + 1} of {len(la)} / {len(lb)}: {show(la)!r} / {show(lb)!r}"


def _chunk_blocks(path: Path) -> tuple[str, dict[int, str]]:
    """chunks.dat's header and its blocks by step."""
    head, blocks, step = [], {}, None
    for line in path.read_text().splitlines(keepends=True):
        if line.startswith("#"):
            head.append(line)
        elif not line.startswith(" "):
            step = int(line.split()[0])
            blocks[step] = line
        else:
            blocks[step] += line
    return "".join(head), blocks


def _assert_same_folders(ref: Path, got: Path, n_dump: int) -> None:
    fr, fg = _files(ref), _files(got)
    lost = {-(-s // n_dump) * n_dump
            for s in json.loads((got / "summary.json").read_text())["tables_resumed"].get("chunks.dat", [])}
    if lost:  # the blocks lost are marked, and only they are missing
        (h_ref, b_ref), (h_got, b_got) = _chunk_blocks(fr.pop("chunks.dat")), _chunk_blocks(fg.pop("chunks.dat"))
        assert h_ref == h_got
        assert b_got == {k: v for k, v in b_ref.items() if k not in lost}
    logs = lambda names: {n for n in names if n.startswith("log.")}  # noqa: E731
    assert set(fr) - logs(fr) == set(fg) - logs(fg)
    differ = []
    for name, path in fr.items():
        if name.startswith("log."):
            continue
        if name in ("state.json", "summary.json"):
            if _without_clock(path) != _without_clock(fg[name]):
                differ.append(f"{name}: {_first_difference(path, fg[name])}")
        elif name.endswith(".restart"):
            continue
        elif path.read_bytes() != fg[name].read_bytes():
            differ.append(f"{name}: {_first_difference(path, fg[name])}")
    assert not differ, "\n".join(differ)


def _kill_and_resume_everywhere(scene: Scene, tmp_path: Path, n_seg: int, n_dump: int) -> None:
    ref = tmp_path / "ref"
    run(scene, ref, np=1, progress=False, exact=True)
    steps = _kill_steps(ref, n_seg, n_dump)
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene.to_toml())
    got = tmp_path / "killed"
    for step in steps:
        _run_and_kill_after(scene_file, got, step)
    summary = run(scene, got, np=1, progress=False, exact=True)
    assert summary["resumed"] == len(steps)
    assert len(list(got.glob("log.part*.lammps"))) == len(steps)
    _assert_same_folders(ref, got, n_dump)


def test_bb_resumed_anywhere_is_the_uninterrupted_run(tmp_path):
    from dem.bb.deck import plan

    scene = tiny("resume")
    p = plan(scene)
    _kill_and_resume_everywhere(scene, tmp_path, p.n_seg, p.n_dump)


def test_ss_resumed_anywhere_is_the_uninterrupted_run(tmp_path):
    from dem.ss.deck import plan

    scene = Scene.from_mapping(SS)
    p = plan(scene)
    _kill_and_resume_everywhere(scene, tmp_path, p.n_seg, p.n_dump)
