"""Atomic writes (theory.kit.files): nothing half-written, one error naming the file and the cause."""

from __future__ import annotations

import errno
import os

import pytest

from theory.kit import files as fileio
from theory.kit.errors import FileWriteError, ShearbandError, WorkError
from theory.kit.files import atomic_path, atomic_write, make_folder


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_atomic_write_text_and_bytes(tmp_path):
    p = atomic_write(tmp_path / "a.txt", "x = 1\n")
    assert p.read_text() == "x = 1\n"
    atomic_write(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    assert _listing(tmp_path) == ["a.txt"]


def test_atomic_path_keeps_the_suffix_and_renames_at_the_end(tmp_path):
    dest = tmp_path / "fig.png"
    with atomic_path(dest) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.name.startswith(".")
        tmp.write_text("data")
        assert not dest.exists()
    assert dest.read_text() == "data" and _listing(tmp_path) == ["fig.png"]


def test_an_error_of_the_writer_removes_the_temporary_and_is_raised_unchanged(tmp_path):
    dest = tmp_path / "t.h5"
    dest.write_text("old")
    with pytest.raises(KeyError):
        with atomic_path(dest) as tmp:
            tmp.write_text("half")
            raise KeyError("writer")
    assert dest.read_text() == "old" and _listing(tmp_path) == ["t.h5"]


def test_a_full_disk_is_one_error_and_leaves_nothing(small_fs):
    fs = small_fs("64k")
    dest = fs / "deck.in"
    with pytest.raises(FileWriteError) as err:
        atomic_write(dest, "x" * 200_000)
    assert str(err.value) == f"cannot write {dest}: No space left on device"
    assert err.value.errno == errno.ENOSPC and err.value.exit_code == 1
    assert _listing(fs) == []


def test_a_read_only_file_system_is_one_error(small_fs):
    fs = small_fs(read_only=True)
    with pytest.raises(FileWriteError) as err:
        atomic_write(fs / "a.json", "{}")
    assert str(err.value) == f"cannot write {fs / 'a.json'}: Read-only file system"
    with pytest.raises(FileWriteError, match="Read-only file system"):
        make_folder(fs / "run" / "sub")
    assert _listing(fs) == []


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EACCES, errno.EROFS])
def test_a_failed_write_removes_its_temporary(tmp_path, monkeypatch, code):
    # root writes through permission bits, so EACCES is simulated here, as are the others
    def fail(fd):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(fileio.os, "fsync", fail)
    dest = tmp_path / "summary.json"
    with pytest.raises(FileWriteError) as err:
        atomic_write(dest, "{}")
    assert str(err.value) == f"cannot write {dest}: {os.strerror(code)}"
    assert isinstance(err.value, WorkError) and isinstance(err.value, OSError)
    assert isinstance(err.value, ShearbandError)
    assert _listing(tmp_path) == []


def test_an_unwritable_folder_when_not_root(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes through permission bits")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(FileWriteError, match="Permission denied"):
            atomic_write(ro / "a", "b")
    finally:
        ro.chmod(0o755)
