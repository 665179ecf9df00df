"""Fixtures shared by the test modules."""

from __future__ import annotations

import contextlib
import os
import subprocess

import pytest


@pytest.fixture
def small_fs(tmp_path):
    """A factory of small file systems: ``small_fs("64k")`` mounts a tmpfs of that size (a disk
    that fills up), ``small_fs(read_only=True)`` a read-only one; each is unmounted at the end.

    Mounting needs root and a kernel that allows it; the test is skipped where it cannot."""
    mounted = []

    def make(size: str = "64k", read_only: bool = False):
        where = tmp_path / f"fs{len(mounted)}"
        where.mkdir()
        opts = f"size={size},mode=0777" + (",ro" if read_only else "")
        if os.geteuid() != 0:
            pytest.skip("mounting a small file system needs root")
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(where)
        return where

    yield make
    for where in reversed(mounted):
        with contextlib.suppress(OSError):
            subprocess.run(["umount", "-l", str(where)], check=False, capture_output=True)
