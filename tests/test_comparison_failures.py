"""Failure paths of the comparison, probed as a user would: each ends in one line on stderr with
the right exit code (2 bad input, 1 a failure of the work or of the file system) and leaves
nothing half-written; and a bare dump's atom types."""

from __future__ import annotations

import errno
import gzip
import zlib
from pathlib import Path

import numpy as np
import pytest

from comparison.cli.main import main
from synthetic import write_dump

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "tests" / "data" / "comparison" / "run"
DUMP = RUN / "production.dump.gz"
SCENE = ROOT / "inputs" / "validate-bb-small.toml"


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    errors = [ln for ln in err if ": error: " in ln]
    assert len(errors) == 1 and errors[0] == err[-1], err     # one line, and the last
    return errors[0]


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())          # hidden temporaries included


# ---------------------------------------------------------------------- damaged dumps
def _cut(tmp_path) -> Path:
    data = DUMP.read_bytes()
    p = tmp_path / "cut.dump.gz"
    p.write_bytes(data[: len(data) // 2])                     # a copy stopped halfway
    with pytest.raises(EOFError):
        gzip.decompress(p.read_bytes())
    return p


def _damaged(tmp_path) -> Path:
    data = bytearray(DUMP.read_bytes())
    data[20:36] = bytes(b ^ 0xFF for b in data[20:36])        # bytes of the first deflate block
    p = tmp_path / "damaged.dump.gz"
    p.write_bytes(bytes(data))
    with pytest.raises(zlib.error):
        gzip.decompress(p.read_bytes())
    return p


@pytest.mark.parametrize("make", [_cut, _damaged], ids=["cut", "damaged"])
@pytest.mark.parametrize("reader", ["numpy", "mdanalysis"])
def test_a_cut_or_damaged_gzip_dump_is_one_line_and_writes_nothing(make, reader, tmp_path, capsys):
    if reader == "mdanalysis":
        pytest.importorskip("MDAnalysis")
    dump = make(tmp_path)
    out = tmp_path / "o"
    out.mkdir()
    rc = main(["extract", str(dump), "--dt", "3e-4", "--reader", reader, "--out", str(out / "p.h5")])
    line = _error(capsys)
    assert rc == 2
    assert dump.name in line and "cut or damaged" in line
    assert _files(out) == []


# ---------------------------------------------------------------------- folders that cannot be written
def test_extract_into_a_read_only_folder(small_fs, capsys):
    ro = small_fs(read_only=True)
    rc = main(["extract", str(DUMP), "--dt", "3e-4", "--out", str(ro / "p.h5")])
    line = _error(capsys)
    assert rc == 1 and "p.h5" in line and "not writable" in line
    assert _files(ro) == []


def test_validate_into_a_read_only_folder(small_fs, capsys):
    ro = small_fs(read_only=True)
    for out in (ro, ro / "report"):                          # the folder itself, or one to be made in it
        rc = main(["validate", str(SCENE), "--out", str(out), "--no-progress"])
        line = _error(capsys)
        assert rc == 1 and "cannot write" in line and str(ro) in line
        assert _files(ro) == []


# ---------------------------------------------------------------------- a full disk
def test_extract_onto_a_full_disk(small_fs, capsys):
    disk = small_fs("64k")                                    # the profiles file takes about 260 kB
    rc = main(["extract", str(DUMP), "--dt", "3e-4", "--out", str(disk / "p.h5")])
    line = _error(capsys)
    assert rc == 1 and "p.h5" in line and "No space left on device" in line
    assert _files(disk) == []                                 # no hidden .p.tmp-* either


def test_extract_when_the_write_fails_halfway(tmp_path, monkeypatch, capsys):
    """The same without root: the writes of theory.kit.files fail with ENOSPC after half the file."""
    import builtins

    import theory.kit.files

    class _Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(theory.kit.files, "open", lambda *a, **k: _Full(builtins.open(*a, **k)), raising=False)
    rc = main(["extract", str(DUMP), "--dt", "3e-4", "--out", str(tmp_path / "p.h5")])
    line = _error(capsys)
    assert rc == 1 and "No space left on device" in line
    assert _files(tmp_path) == []


# ---------------------------------------------------------------------- a bare dump's atom types
def _two_type_dump(path: Path) -> Path:
    """A pour-like bare dump: 40 spheres of type 1 and 40 of type 2 in a 10 x 10 x 10 box,
    no walls (as LAMMPS's examples/granular/in.pour.flatwall)."""
    rng = np.random.default_rng(3)
    frames = []
    for k in range(3):
        pos = rng.uniform(1.0, 9.0, size=(80, 3))
        frames.append({"step": 100 * k, "pos": pos, "vel": np.zeros((80, 3)), "types": np.repeat([1, 2], 40),
                       "lo": (0.0, 0.0, 0.0), "hi": (10.0, 10.0, 10.0)})
    write_dump(path, frames)
    return path


def test_a_bare_dump_bins_every_atom_type_and_says_so(tmp_path, capsys):
    dump = _two_type_dump(tmp_path / "pour.dump")
    import h5py

    assert main(["extract", str(dump), "--out", str(tmp_path / "all.h5")]) == 0
    out = capsys.readouterr().out
    assert "binned atom types: 1, 2 (every type of the dump)" in out
    assert main(["extract", str(dump), "--flow-types", "1", "--out", str(tmp_path / "one.h5")]) == 0
    assert "binned atom types: 1 (--flow-types)" in capsys.readouterr().out
    volume = {}
    for name in ("all", "one"):
        with h5py.File(tmp_path / f"{name}.h5", "r") as h5:
            nu, w, area = h5["profiles/nu"][()], float(h5.attrs["bin_width"]), float(h5.attrs["area"])
            volume[name] = float(np.nansum(nu) * w * area)
    sphere = np.pi / 6                                       # d = 1
    assert volume["all"] == pytest.approx(80 * sphere, rel=1e-9)
    assert volume["one"] == pytest.approx(40 * sphere, rel=1e-9)
