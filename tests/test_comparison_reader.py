"""Reading LAMMPS dumps: column orders, conventions, box origin, masses, dt, bad files."""

import gzip
import math

import numpy as np
import pytest

pytest.importorskip("MDAnalysis")

from theory.kit.errors import DumpError
from comparison.measure.reader import FastDump, LammpsDump, iter_contacts
from synthetic import write_contacts, write_dump
from theory.kit.errors import ParameterError, ShearbandError

LO, HI = (-3.0, -2.5, 1.0), (3.0, 7.5, 7.0)     # a box whose origin is not at 0


def _frames(n_frames=2, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_frames):
        pos = np.column_stack([rng.uniform(-3, 3, 5), rng.uniform(-2, 7, 5), rng.uniform(1, 7, 5)])
        vel = rng.normal(size=(5, 3))
        out.append({"step": 1000 + 50 * k, "pos": pos, "vel": vel, "types": [1, 1, 2, 3, 1],
                    "radius": [0.5, 0.5, 0.5, 0.6, 0.4]})
    return out


@pytest.mark.parametrize("columns", [
    ("id", "type", "radius", "mass", "x", "y", "z", "vx", "vy", "vz"),
    ("vz", "y", "mass", "id", "x", "c_extra", "radius", "vx", "z", "type", "vy", "q"),
    ("id", "type", "radius", "mass", "xs", "ys", "zs", "vx", "vy", "vz"),
    ("id", "type", "radius", "mass", "xu", "yu", "zu", "vx", "vy", "vz", "ix"),
    ("id", "type", "diameter", "mass", "xsu", "ysu", "zsu", "vx", "vy", "vz"),
])
@pytest.mark.parametrize("suffix", ["", ".gz"])
@pytest.mark.parametrize("Reader", [LammpsDump, FastDump])
def test_any_column_order_convention_and_compression(tmp_path, columns, suffix, Reader):
    frames = _frames()
    # atoms written out of id order: the reader sorts by id
    for fr in frames:
        fr["order"] = [3, 0, 4, 1, 2]
    path = tmp_path / f"a.dump{suffix}"
    write_dump(path, frames, lo=LO, hi=HI, columns=columns, extra={"c_extra": 7.0, "q": -1.0, "ix": 0})
    got = list(Reader(path, dt=0.002))
    assert len(got) == 2
    for fr, g in zip(frames, got):
        # positions in the simulation's own frame (MDAnalysis alone would subtract LO), float64
        np.testing.assert_allclose(g.pos, fr["pos"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(g.vel, fr["vel"], rtol=1e-14)
        np.testing.assert_array_equal(g.ids, [1, 2, 3, 4, 5])
        np.testing.assert_array_equal(g.types, [1, 1, 2, 3, 1])
        np.testing.assert_allclose(g.radius, [0.5, 0.5, 0.5, 0.6, 0.4])
        np.testing.assert_allclose(g.lo, LO)
        np.testing.assert_allclose(g.hi, HI)
        assert list(g.periodic) == [True, False, True]
        assert g.time == pytest.approx(fr["step"] * 0.002, rel=1e-15)


def test_mass_column_is_used_and_never_guessed(tmp_path):
    frames = _frames(1)
    frames[0]["mass"] = [2.0, 3.0, 4.0, 5.0, 6.0]          # nothing a guess from types would give
    write_dump(tmp_path / "m.dump", frames, lo=LO, hi=HI)
    (g,) = LammpsDump(tmp_path / "m.dump")
    np.testing.assert_allclose(g.mass, [2, 3, 4, 5, 6])
    assert g.time is None                                    # no dt given: no invented time


def test_bare_dump_takes_diameter_and_density(tmp_path):
    frames = _frames(1)
    write_dump(tmp_path / "b.dump", frames, lo=LO, hi=HI, columns=("id", "x", "y", "z", "vx", "vy", "vz"))
    with pytest.raises(ParameterError, match="diameter"):
        LammpsDump(tmp_path / "b.dump")
    with pytest.raises(ParameterError, match="density"):
        LammpsDump(tmp_path / "b.dump", diameter=1.0)
    (g,) = LammpsDump(tmp_path / "b.dump", diameter=2.0, density=3.0)
    np.testing.assert_allclose(g.radius, 1.0)
    np.testing.assert_allclose(g.mass, 3.0 * 4 / 3 * math.pi)      # rho * pi d^3 / 6
    np.testing.assert_array_equal(g.types, 1)


def _write_text(path, text):
    if path.suffix == ".gz":
        with gzip.open(path, "wt") as fh:
            fh.write(text)
    else:
        path.write_text(text)


@pytest.mark.parametrize("suffix", ["", ".gz"])
@pytest.mark.parametrize("Reader", [LammpsDump, FastDump])
def test_truncated_dump_names_file_and_frame(tmp_path, suffix, Reader):
    src = tmp_path / "full.dump"
    write_dump(src, _frames(3), lo=LO, hi=HI)
    lines = src.read_text().splitlines(keepends=True)
    cut = tmp_path / f"cut.dump{suffix}"
    _write_text(cut, "".join(lines[: 14 * 2 + 11]))          # two whole frames and part of the third
    d = Reader(cut)
    with pytest.raises(DumpError) as err:
        list(d)
    msg = str(err.value)
    assert "cut.dump" in msg and "frame 2" in msg and "truncated" in msg
    assert err.value.frame == 2
    assert isinstance(err.value, ShearbandError) and isinstance(err.value, ValueError)


@pytest.mark.parametrize("Reader", [LammpsDump, FastDump])
def test_malformed_number_names_frame(tmp_path, Reader):
    src = tmp_path / "bad.dump"
    write_dump(src, _frames(3), lo=LO, hi=HI)
    lines = src.read_text().splitlines(keepends=True)
    lines[14 + 9 + 2] = lines[14 + 9 + 2].replace(" ", " abc ", 1)   # an atom line of frame 1
    src.write_text("".join(lines))
    with pytest.raises(DumpError, match=r"bad.dump, frame 1"):
        list(Reader(src))


def test_not_a_dump_and_missing_columns(tmp_path):
    p = tmp_path / "x.dump"
    p.write_text("hello\n")
    with pytest.raises(DumpError, match="not a LAMMPS per-atom dump"):
        LammpsDump(p)
    write_dump(p, _frames(1), columns=("id", "type", "radius", "mass", "x", "y", "z"))
    with pytest.raises(DumpError, match="no velocity columns"):
        LammpsDump(p)
    with pytest.raises(ParameterError, match="dump: file not found"):
        LammpsDump(tmp_path / "nope.dump")


def test_atom_count_change_is_an_error(tmp_path):
    f = _frames(2)
    f[1]["pos"] = f[1]["pos"][:4]
    f[1]["vel"] = f[1]["vel"][:4]
    f[1]["types"] = f[1]["types"][:4]
    f[1]["radius"] = f[1]["radius"][:4]
    write_dump(tmp_path / "n.dump", f)
    with pytest.raises(DumpError, match="frame 1"):
        list(LammpsDump(tmp_path / "n.dump"))


def test_contact_dump_named_and_positional(tmp_path):
    rows = [[3, 7, 1.0, 2.0, 3.0, 0.1, 0.2, 0.3]]
    write_contacts(tmp_path / "c.dump", [{"step": 5, "rows": rows}],
                   names=("id1", "id2", "fnx", "fny", "fnz", "ftx", "fty", "ftz"))
    (c,) = iter_contacts(tmp_path / "c.dump")
    assert c.step == 5 and c.id1[0] == 3 and c.id2[0] == 7
    np.testing.assert_allclose(c.force[0], [1.1, 2.2, 3.3])          # normal + tangential
    assert c.branch is None
    write_contacts(tmp_path / "p.dump", [{"step": 5, "rows": rows}],
                   names=tuple(f"c_a[{k}]" for k in range(1, 9)))
    (c,) = iter_contacts(tmp_path / "p.dump")                          # contract: ids, f, branch
    np.testing.assert_allclose(c.force[0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(c.branch[0], [0.1, 0.2, 0.3])
    text = (tmp_path / "c.dump").read_text().splitlines()
    (tmp_path / "t.dump").write_text("\n".join(text[:-1]) + "\n")     # entry missing
    with pytest.raises(DumpError, match="t.dump, frame 0"):
        list(iter_contacts(tmp_path / "t.dump"))
