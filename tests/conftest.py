"""Fixtures shared by the test modules.

Shared plain helpers (the tiny DEM scene, the parts of a rendered deck) are in ``helpers.py``,
the dump writer in ``synthetic.py``; no test module imports another.
"""

from __future__ import annotations

import compileall
import contextlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import cli

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"


def _lmp_found() -> bool:
    """LAMMPS where the harness looks for it: beside this Python, or on PATH."""
    here = Path(sys.executable).parent / "lmp"
    return (here.exists() and os.access(here, os.X_OK)) or shutil.which("lmp") is not None


def pytest_sessionstart(session):
    """The packages compiled to bytecode once, before the tests: many tests start ``shearband``
    as a process, and where PYTHONDONTWRITEBYTECODE is set (this machine sets it) each such
    process would compile every project module it imports again (about 0.6 s a process)."""
    for package in ("theory", "dem", "comparison"):
        compileall.compile_dir(str(ROOT / package), quiet=1)


def pytest_collection_modifyitems(config, items):
    """``dem``-marked tests run LAMMPS: skipped, with the reason, where no lmp is found."""
    if _lmp_found():
        return
    skip = pytest.mark.skip(reason=f"no lmp beside {sys.executable} or on PATH (pip install 'shearband[dem]')")
    for item in items:
        if "dem" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def shearband():
    """Run ``shearband ARGS...`` in a fresh process from the project root; returns the
    CompletedProcess (text stdout and stderr)."""
    def run(*args, cwd=ROOT, timeout=600):
        return subprocess.run([sys.executable, "-m", "comparison.cli.main", *map(str, args)], capture_output=True,
                              text=True, cwd=cwd, timeout=timeout)
    return run


@pytest.fixture
def shearband_json():
    """Run ``shearband ARGS...`` in this process (:func:`helpers.cli`, from the project root or
    ``cwd``), assert that it exits 0 and return what it printed, parsed as JSON.  The JSON
    contract does not need a process of its own; :func:`shearband` tests the process."""
    def run(*args, cwd=ROOT):
        r = cli(*args, cwd=cwd)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)
    return run


@pytest.fixture
def main_json(shearband_json):
    """:func:`shearband_json` with the arguments as one list."""
    return lambda argv: shearband_json(*argv)


@pytest.fixture
def comparison_run(tmp_path) -> Path:
    """A copy of tests/data/comparison/run (a short real run folder, see its README) to change."""
    src = DATA / "comparison" / "run"
    if not (src / "summary.json").is_file():
        pytest.skip("tests/data/comparison/run missing")
    dst = tmp_path / "run"
    shutil.copytree(src, dst)
    return dst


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
