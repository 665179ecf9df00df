"""The guide's commands work as written (docs/guide.md).

The guide marks the blocks this test runs with a ``<!-- guide-test -->`` line before their
```` ```sh ```` fence: the tiny variants of its three parts. They run in order, each in one bash
with ``set -e``, in a scratch folder that holds a copy of ``inputs/``, with ``shearband`` the
command of this checkout. Each must exit with 0, and every ``runs/...`` or ``out/...`` path they
name must exist afterwards. The full-size folder names of the guide and the README that carry a
scene hash (``<scene>-<12 hex digits>``) are checked against the names the harness gives them.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "guide.md"
README = ROOT / "README.md"
MARK = "<!-- guide-test -->"

pytestmark = [pytest.mark.long, pytest.mark.dem]


def guide_blocks(text: str) -> list[str]:
    """The ```sh blocks that follow a guide-test mark, in order."""
    blocks = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.strip() != MARK:
            continue
        assert lines[i + 1].strip() == "```sh", f"guide line {i + 2}: a guide-test mark must precede a ```sh fence"
        end = lines.index("```", i + 2)
        blocks.append("\n".join(lines[i + 2:end]))
    return blocks


def named_paths(block: str) -> list[str]:
    """The runs/... and out/... paths a block names (those without shell variables)."""
    found = []
    for tok in shlex.split(block, comments=True):
        if re.match(r"(runs|out)/", tok) and "$" not in tok:
            found.append(tok.rstrip("/"))
    return found


def test_guide_has_the_three_parts_tested():
    text = GUIDE.read_text()
    blocks = guide_blocks(text)
    assert len(blocks) == 3
    assert "shearband dem run" in blocks[0]
    assert "shearband validate" in blocks[1] and "shearband compare" in blocks[1]
    assert "shearband decompose" in blocks[1]
    assert "shearband calibrate" in blocks[2] and "--walls" in blocks[2] and "--model" in blocks[2]


def _env(bindir: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PATH"] = str(bindir) + os.pathsep + env.get("PATH", "")
    return env


def _shearband_command(bindir: Path) -> None:
    """A ``shearband`` on PATH that runs this checkout's code with this Python, through the entry
    point that pyproject.toml declares."""
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    module, func = scripts["shearband"].split(":")
    bindir.mkdir()
    exe = bindir / "shearband"
    code = f"import sys; from {module} import {func}; sys.exit({func}())"
    exe.write_text(f"#!/bin/sh\nexec {shlex.quote(sys.executable)} -c {shlex.quote(code)} \"$@\"\n")
    exe.chmod(0o755)


def test_hashed_folder_names_are_the_harness_names(tmp_path):
    """Every ``<scene>-<hash>`` folder the guide or the README names is the one the harness gives
    that scene."""
    bindir = tmp_path / "bin"
    _shearband_command(bindir)
    names = set(re.findall(r"\b([a-z][a-z0-9_.-]*?)-([0-9a-f]{12})\b", GUIDE.read_text() + README.read_text()))
    assert names, "the guide names no hashed folder"
    for scene, digest in sorted(names):
        toml = ROOT / "inputs" / f"{scene}.toml"
        assert toml.is_file(), f"the guide names {scene}-{digest}, but there is no {toml}"
        r = subprocess.run(["shearband", "dem", "deck", str(toml), "--out", str(tmp_path / "decks")],
                           capture_output=True, text=True, env=_env(bindir), timeout=120)
        assert r.returncode == 0, r.stderr
        assert (tmp_path / "decks" / f"{scene}-{digest}").is_dir(), (
            f"the guide names {scene}-{digest}; the harness names it {sorted(os.listdir(tmp_path / 'decks'))}")


def test_guide_commands_run(tmp_path):
    work = tmp_path / "clone"
    work.mkdir()
    shutil.copytree(ROOT / "inputs", work / "inputs")
    bindir = tmp_path / "bin"
    _shearband_command(bindir)
    env = _env(bindir)
    for n, block in enumerate(guide_blocks(GUIDE.read_text()), start=1):
        r = subprocess.run(["bash", "-e", "-c", block], cwd=work, capture_output=True, text=True,
                           env=env, timeout=900)
        assert r.returncode == 0, f"guide block {n} failed:\n{block}\n--- stderr:\n{r.stderr[-3000:]}"
        for path in named_paths(block):
            assert (work / path).exists(), f"guide block {n} names {path}, which it did not make"
    assert (work / "out" / "cal-tiny" / "model.toml").is_file()
    assert (work / "runs" / "bb-tiny" / "summary.json").is_file()
