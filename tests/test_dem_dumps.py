"""The one parser of LAMMPS text dumps (dem.dumps): frames, triclinic boxes, cut files, tails."""

import gzip

import numpy as np
import pytest

from dem import dumps, order
from theory.kit.errors import DumpError


def _atoms_frame(step, rows, bounds, words="pp pp pp"):
    head = ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(len(rows)), f"ITEM: BOX BOUNDS {words}"]
    head += [" ".join(repr(v) for v in b) for b in bounds]
    head.append("ITEM: ATOMS id type x y z")
    return "\n".join(head + [" ".join(str(v) for v in r) for r in rows]) + "\n"


def test_triclinic_box_from_lammps_bounding_box(tmp_path):
    # box 0..4 x 0..2 x 0..5 with tilt xy: LAMMPS writes x as its bounding box,
    # xlo + min(0, xy, xz, xy + xz) .. xhi + max(0, xy, xz, xy + xz) (read_dump / dump docs)
    text = ""
    for step, xy in ((0, 1.0), (10, -1.5)):
        bounds = [(min(0.0, xy), 4.0 + max(0.0, xy), xy), (0.0, 2.0, 0.0), (0.0, 5.0, 0.0)]
        text += _atoms_frame(step, [(1, 1, 0.5, 0.5, 0.5), (2, 1, 1.5, 1.0, 2.0)], bounds, "xy xz yz pp pp pp")
    (tmp_path / "t.dump").write_text(text)
    got = list(dumps.frames(tmp_path / "t.dump"))
    assert [f.step for f in got] == [0, 10] and [f.index for f in got] == [0, 1]
    for f, xy in zip(got, (1.0, -1.5)):
        assert f.triclinic
        b = dumps.box(f)
        assert (b["xlo"], b["lx"], b["ly"], b["lz"], b["xy"]) == (0.0, 4.0, 2.0, 5.0, xy)
        assert b["volume"] == 40.0
        np.testing.assert_array_equal(f.by_column()["z"], [0.5, 2.0])


def test_cut_or_damaged_files_name_the_frame(tmp_path):
    frame = _atoms_frame(5, [(1, 1, 0.1, 0.2, 0.3), (2, 1, 0.4, 0.5, 0.6)], [(0, 1), (0, 1), (0, 1)])
    text = frame + frame.replace("\n5\n", "\n6\n", 1)
    cut = tmp_path / "cut.dump.gz"
    with gzip.open(cut, "wt") as fh:
        fh.write(text[:-12])                          # the last atom line of frame 1 cut short
    with pytest.raises(DumpError) as err:
        list(dumps.frames(cut))
    assert err.value.frame == 1 and err.value.step == 6 and "truncated" in str(err.value)
    damaged = tmp_path / "damaged.dump.gz"
    damaged.write_bytes(gzip.compress(text.encode())[:-20])
    with pytest.raises(DumpError, match="cut or damaged"):
        list(dumps.frames(damaged))
    # a per-atom dump read as a dump local is refused at its first frame
    (tmp_path / "a.dump").write_text(text)
    with pytest.raises(DumpError, match=r"a.dump, frame 0 \(step 5\).*NUMBER OF ENTRIES"):
        list(dumps.frames(tmp_path / "a.dump", kind="local"))


def test_last_frames_read_from_the_tail_are_the_last_frames(tmp_path):
    rng = np.random.default_rng(3)
    text = ""
    for step in range(0, 400, 10):
        rows = [(k + 1, 1 + k % 3, *rng.uniform(0, 10, 3).round(15)) for k in range(40)]
        text += _atoms_frame(step, rows, [(0.0, 10.0), (-1.0, 12.0), (0.0, 10.0)], "pp ff pp")
    path = tmp_path / "production.dump"
    path.write_text(text)
    every = list(dumps.frames(path))
    tail = order.last_frames(path, 3)
    assert len(tail) == 3
    for t, f in zip(tail, every[-3:]):
        for c in ("type", "x", "y", "z"):
            np.testing.assert_array_equal(t[c], f.by_column()[c])
