"""dem's failure paths: each is one line on stderr with its exit code (2 bad input, 1 a failure of
the work or the file system), and leaves nothing half-written."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from comparison.cli.main import main
from theory.kit.errors import FileWriteError

ROOT = Path(__file__).resolve().parents[1]
SCENE = ["--case", "BB", "--U", "1", "--H", "5", "--wall-area", "25"]


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "comparison.cli.main", *args], capture_output=True, text=True, cwd=cwd)


def _one_line(r, code: int) -> str:
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    return r.stderr.strip()


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("action", ["deck", pytest.param("run", marks=pytest.mark.dem)])
def test_a_read_only_folder_is_one_line_and_exit_1(small_fs, action):
    fs = small_fs(read_only=True)
    err = _one_line(_cli("dem", action, *SCENE, "--out", str(fs / "runs")), 1)
    assert f"cannot write {fs / 'runs'}" in err and "Read-only file system" in err
    assert _files(fs) == []


def test_a_folder_without_permission_is_one_line_and_exit_1(tmp_path, monkeypatch, capsys):
    # root writes through permission bits: the refusal of the file system is simulated
    import theory.kit.files as fileio

    real = fileio.os.replace

    def refuse(src, dst):
        if str(dst).endswith("deck.in"):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
        return real(src, dst)

    monkeypatch.setattr(fileio.os, "replace", refuse)
    assert main(["dem", "deck", *SCENE, "--out", str(tmp_path), "--exact-out"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"shearband dem: error: cannot write {tmp_path / 'deck.in'}: Permission denied"
    assert "deck.in" not in _files(tmp_path) and not any(".tmp" in f for f in _files(tmp_path))


def test_a_full_disk_while_writing_the_deck_leaves_no_deck(tmp_path, small_fs):
    # the sizes of the three files, from a deck written where there is room
    ref = tmp_path / "ref"
    assert _cli("dem", "deck", *SCENE, "--out", str(ref), "--exact-out").returncode == 0
    page = 4096
    pages = {n: -(-(ref / n).stat().st_size // page) for n in ("scene.toml", "walls.data", "deck.in")}
    assert pages["deck.in"] >= 2, pages
    # a disk with room for scene.toml and walls.data, and one page of deck.in
    fs = small_fs(f"{(pages['scene.toml'] + pages['walls.data'] + 1) * page}")
    folder = fs / "run"
    err = _one_line(_cli("dem", "deck", *SCENE, "--out", str(folder), "--exact-out"), 1)
    assert err == f"shearband dem: error: cannot write {folder / 'deck.in'}: No space left on device"
    assert _files(folder) == ["restart", "scene.toml", "walls.data"]
    assert (folder / "walls.data").read_text() == (ref / "walls.data").read_text()


def test_a_launcher_that_does_not_exist_is_refused_before_any_work(tmp_path):
    err = _one_line(_cli("dem", "run", *SCENE, "--out", str(tmp_path / "runs"), "--launcher",
                         "nonexistent-mpirun -n 2"), 1)
    assert err.startswith("shearband dem: error: cannot start nonexistent-mpirun: no such executable")
    assert "'nonexistent-mpirun -n 2'" in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.dem
def test_a_launcher_that_cannot_start_is_one_line_and_exit_1(tmp_path):
    bad = tmp_path / "launcher"
    bad.write_text("#!/nonexistent/interpreter\n")
    bad.chmod(0o755)
    err = _one_line(_cli("dem", "run", *SCENE, "--out", str(tmp_path / "runs"), "--launcher", f"{bad} -n 2",
                         "--no-progress"), 1)
    assert err.startswith(f"shearband dem: error: cannot start {bad}: ")
    # nothing in the run folder says finished
    (folder,) = (tmp_path / "runs").iterdir()
    assert not (folder / "summary.json").exists()


def _failed_launch(tmp_path, capsys, launcher: str, *flags) -> tuple[str, Path]:
    """``dem run`` under ``launcher``, which never starts LAMMPS (the harness still looks for lmp
    first): its stderr and the run folder."""
    assert main([*flags, "dem", "run", *SCENE, "--out", str(tmp_path / "runs"), "--launcher", launcher,
                 "--no-progress"]) == 1
    (folder,) = (tmp_path / "runs").iterdir()
    assert not (folder / "summary.json").exists()
    return capsys.readouterr().err, folder


@pytest.mark.dem  # finds lmp (the launcher never starts it)
class TestALauncherThatNeverStartsLammps:
    """``dem run`` under a launcher that fails (:func:`_failed_launch`): what the error says."""

    def test_a_launcher_that_fails_at_once_says_so_and_names_no_log(self, tmp_path, capsys):
        err, folder = _failed_launch(tmp_path, capsys, "false")
        assert err == ("shearband dem: error: the launcher 'false' ended (return code 1) before LAMMPS wrote its log: "
                       "no output\n")
        assert not (folder / "log.lammps").exists()

    def test_a_failing_launcher_is_quoted_and_shown_whole_with_v(self, tmp_path, capsys):
        launcher = "sh -c 'echo starting; echo hydra: cannot connect to host >&2; exit 3' sh"
        err, folder = _failed_launch(tmp_path, capsys, launcher)
        assert len(err.splitlines()) == 1 and "log.lammps" not in err and not (folder / "log.lammps").exists()
        assert "(return code 3)" in err and err.rstrip().endswith("last output line 'hydra: cannot connect to host'")
        err, _ = _failed_launch(tmp_path, capsys, launcher, "-v")
        lines = err.splitlines()
        i = next(k for k, ln in enumerate(lines) if ln.startswith("shearband dem: error: "))
        assert lines[i + 1:] == ["starting", "hydra: cannot connect to host"]

    def test_a_launcher_that_fails_after_lammps_started_names_the_log(self, tmp_path, capsys):
        launcher = "sh -c 'echo LAMMPS started > log.lammps; echo rank 0 exited on signal 9; exit 137' sh"
        err, folder = _failed_launch(tmp_path, capsys, launcher)
        assert err == (f"shearband dem: error: LAMMPS failed (return code 137): last output line "
                       f"'rank 0 exited on signal 9' (see {folder / 'log.lammps'})\n")


def test_wall_area_1_is_refused_as_a_failure_before_any_work(tmp_path):
    err = _one_line(_cli("dem", "deck", "--case", "BB", "--U", "1", "--H", "5", "--wall-area", "1",
                         "--out", str(tmp_path / "runs")), 2)
    assert "wall_area: too small" in err and "would overlap" in err
    assert "limit" not in err  # the number that failed is named, not a limit it met
    assert not (tmp_path / "runs").exists()


def test_validate_refuses_wall_area_1_before_the_theory_stage(tmp_path):
    err = _one_line(_cli("validate", str(ROOT / "inputs" / "validate-bb-small.toml"), "--wall-area", "1",
                         "--out", str(tmp_path / "v"), "--no-progress"), 2)
    assert "wall_area: too small" in err
    assert not (tmp_path / "v").exists()


def test_file_write_error_is_a_work_error_with_exit_code_1():
    e = FileWriteError("/x/deck.in", "No space left on device", errno.ENOSPC)
    assert e.exit_code == 1 and isinstance(e, OSError) and e.errno == errno.ENOSPC
    assert str(e) == "cannot write /x/deck.in: No space left on device"
