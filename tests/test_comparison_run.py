"""The short real run (tests/data/comparison/run, made by deck.in) and the extract command."""

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("MDAnalysis")

from comparison.measure.consistency import chunks_check, momentum_check, volume_check
from theory.kit.errors import RunFolderError
from comparison.measure.extract import extract_run
from comparison.measure.profiles import Profiles
from comparison.measure.reader import iter_contacts
from comparison.cli.main import main
from dem.runfolder import RunFolder, read_chunks, read_walls
from theory.kit.scene import Scene

DATA = Path(__file__).parent / "data" / "comparison"
RUN = DATA / "run"


@pytest.fixture(scope="module")
def prof():
    return extract_run(RUN, bin_width=0.25, block_frames=1)


def test_volume_of_the_real_run(prof):
    c = volume_check(prof)
    assert c["ok"] and c["rel_error"] < 1e-12
    assert prof.sphere_volume() == pytest.approx(250 * np.pi / 6, rel=1e-14)      # 200 + 2 x 25 spheres


def test_density_and_velocity_equal_lammps_fix_ave_chunk(prof):
    ch = read_chunks(RUN / "chunks.dat")
    c = chunks_check(prof, ch)
    assert c["exact"], c
    assert c["max_rel_n"] < 1e-12 and c["max_rel_vx"] < 1e-12


def test_contact_forces_on_the_walls_equal_lammps_wall_forces():
    walls = read_walls(RUN / "walls.dat")
    tops = range(26, 51)
    for k, c in enumerate(iter_contacts(RUN / "contacts.dump.gz")):
        on2 = np.isin(c.id2, tops)
        on1 = np.isin(c.id1, tops)
        F = -c.force[on2].sum(axis=0) + c.force[on1].sum(axis=0)    # force on the top wall from the flow
        ref = np.array([walls["fx_top"][k], walls["fy_top"][k]])
        # first frame: the same forces to round-off; later: pair/local re-evaluates the
        # velocity-dependent parts at v(t+dt) (see README), well under 2 percent
        rtol = 1e-9 if k == 0 else 2e-2
        np.testing.assert_allclose(F[:2], ref, rtol=rtol, atol=rtol * np.abs(ref).max())


def _edit_summary(run: Path, **changes):
    s = json.loads((run / "summary.json").read_text())
    s.update(changes)
    (run / "summary.json").write_text(json.dumps(s))


def _refused(run: Path, words: str) -> None:
    """RunFolder.open refuses the folder ``run`` with a RunFolderError that says ``words``."""
    with pytest.raises(RunFolderError, match=words):
        RunFolder.open(run)


def test_unfinished_run_is_refused(comparison_run):
    run = comparison_run
    _edit_summary(run, complete=False)
    _refused(run, "did not finish")
    (run / "summary.json").unlink()
    _refused(run, "no summary.json")


def test_cli_extract_prints_json_and_writes_hdf5(tmp_path, main_json):
    out = tmp_path / "p.h5"
    js = main_json(["extract", str(RUN), "--bin-width", "0.5", "--out", str(out), "--json"])
    assert js["bin_width"] == 0.5 and js["has_stress"]
    row = next(r for r in js["bins"] if r["nu"] and r["nu"] > 0.3)
    for k in ("y", "nu", "u", "T", "sigma_xy", "sigma_yy", "nu_se", "u_se", "T_se", "sigma_xy_se", "sigma_yy_se"):
        assert k in row
    # centres are also counted on chunks.dat's own 0.25 bins, so the check holds at 0.5 bins too
    assert js["checks"]["chunks"]["exact"] is True and js["checks"]["chunks"]["bins"] == 64
    import h5py

    with h5py.File(out) as h5:
        scene = Scene.load(RUN / "scene.toml")
        assert h5.attrs["scene_hash"] == scene.hash
        assert json.loads(h5.attrs["scene"]) == scene.to_dict()
        assert "created" in h5.attrs
        versions = json.loads(h5.attrs["versions"])
        assert "MDAnalysis" in versions and "numpy" in versions
        np.testing.assert_allclose(h5["profiles/nu"][:], [r["nu"] or 0 for r in js["bins"]], atol=1e-15)
    back = Profiles.from_hdf5(out)
    ref = extract_run(RUN, bin_width=0.5)
    np.testing.assert_allclose(back.T, ref.T, rtol=1e-14, equal_nan=True)
    np.testing.assert_allclose(back.se("sigma_yy"), ref.se("sigma_yy"), rtol=1e-14, equal_nan=True)
    assert [p.name for p in tmp_path.iterdir()] == ["p.h5"]


def test_cli_truncated_dump_writes_no_profile(tmp_path, capsys):
    with gzip.open(RUN / "production.dump.gz", "rt") as fh:
        lines = fh.readlines()
    cut = tmp_path / "cut.dump.gz"
    with gzip.open(cut, "wt") as fh:
        fh.writelines(lines[: 259 * 5 + 100])            # 5 whole frames of 259 lines, then part of one
    out = tmp_path / "p.h5"
    rc = main(["extract", str(cut), "--out", str(out), "--dt", "3e-4"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1
    assert "cut.dump.gz" in err and "frame 5" in err
    assert list(tmp_path.iterdir()) == [cut]             # nothing written, not even a temporary


@pytest.mark.parametrize("argv, word", [
    (["extract", str(RUN), "--bin-width", "0"], "--bin-width"),
    (["extract", str(RUN), "--axis", "w"], "--axis"),
    (["extract", str(RUN), "--block-frames", "0"], "--block-frames"),
    (["extract", "nope.dump"], "dump: file not found"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, word, capsys):
    with pytest.raises(SystemExit) as ex:
        rc = main(argv)
        raise SystemExit(rc)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) <= 2   # argparse adds a usage line


def _lammps():
    import sys

    bindir = Path(sys.executable).parent
    return bindir if (bindir / "lmp").exists() and (bindir / "mpirun").exists() else None


@pytest.mark.dem
@pytest.mark.skipif(_lammps() is None, reason="needs lmp and mpirun next to the Python interpreter")
@pytest.mark.long
def test_momentum_balance_of_a_steady_run(tmp_path):
    """Stress uniform across the gap and equal to the wall tractions of the same run."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_fixture", DATA / "make_fixture.py")
    mf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mf)
    run = mf.make_run(tmp_path / "run", gz=False, nequil=150000, nprod=20000, every=100)
    rf = RunFolder.open(run)
    prof = extract_run(rf, bin_width=0.25, block_frames=10)
    walls = rf.wall_tractions()
    yb, yt = rf.y_walls
    c = momentum_check(prof, walls, yb, yt)
    assert c["ok"], c
    assert c["sigma_yy"]["rel_diff"] < 0.03 and c["sigma_xy"]["rel_diff"] < 0.06
    assert chunks_check(prof, read_chunks(run / "chunks.dat"))["exact"]


def test_numpy_reader_gives_the_same_profiles(prof):
    fast = extract_run(RUN, bin_width=0.25, block_frames=1, reader="numpy")
    for k in prof.sums:
        np.testing.assert_array_equal(fast.sums[k], prof.sums[k])


def test_chunks_of_a_resumed_run_and_a_changed_scene(comparison_run):
    run = comparison_run
    text = (run / "chunks.dat").read_text().splitlines(keepends=True)
    header = text[:3]
    body = text[3:]
    half = 1 + 64                                    # one block: its head line and 64 rows
    (run / "chunks.dat").write_text("".join(header + body[: 5 * half] + header + body[5 * half:]))
    a, b = read_chunks(RUN / "chunks.dat"), read_chunks(run / "chunks.dat")
    np.testing.assert_array_equal(a["steps"], b["steps"])
    np.testing.assert_array_equal(a["n"], b["n"])
    _edit_summary(run, scene_hash="0" * 64)
    _refused(run, "scene changed")


def test_cli_extract_bare_dumps_with_scene(tmp_path, main_json):
    out = tmp_path / "bare.h5"
    js = main_json(["extract", str(RUN / "production.dump.gz"), "--contacts", str(RUN / "contacts.dump.gz"),
                    "--scene", str(RUN / "scene.toml"), "--dt", "3e-4", "--reader", "numpy", "--out", str(out),
                    "--json"])
    scene = Scene.load(RUN / "scene.toml")
    assert js["scene_hash"] == scene.hash and js["has_stress"] and js["n_frames"] == 11
    back = Profiles.from_hdf5(out)
    ref = extract_run(RUN, bin_width=0.25)
    np.testing.assert_allclose(back.sigma_yy, ref.sigma_yy, rtol=1e-13)
    assert back.meta["dt"] == 3e-4
