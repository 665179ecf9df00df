"""Bad input refused before any work: one line on stderr, exit code 2, nothing left behind.

Scene names that would leave ``--out``, files that are not UTF-8 text or are folders, sizes
beyond the machine (wall area, sphere count, sweep and paper points), numbers that are not
finite or out of range, run folders of the wrong case, and the refusals of ``decompose``,
``bands``, ``slurm`` and ``sweep-dem`` that happen before anything is written.  The commands
run in this process (:func:`comparison.cli.main`); none starts LAMMPS: where a refusal missed
would start the work, the work is a stand-in that fails the test.
"""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import pytest

from comparison.cli.main import main
from theory.kit.errors import ParameterError
from theory.kit.scene import MAX_DEM_SPHERES, MAX_NAME_LENGTH, MAX_SEED, MAX_WALL_AREA, Scene

from helpers import tiny_toml

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "inputs" / "dem-bb-tiny.toml"
NOT_UTF8 = b'case = "BB"\nU = 1.0\nname = "\xff\xfe"\n'


def refused(argv, capsys, code: int = 2) -> str:
    """The one line that ``shearband ARGV`` prints on stderr, asserting the exit code and that
    nothing was printed on stdout.  An argparse refusal (SystemExit) counts as a return."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc == code, (rc, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert out == ""
    return err.strip()


def files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def scene_file(folder: Path, name: str, text: str) -> Path:
    f = folder / name
    f.write_text(text)
    return f


def fail_if_called(what: str):
    def stand_in(*args, **kwargs):
        raise AssertionError(f"{what} started: the input was not refused before the work")
    return stand_in


def no_work(monkeypatch) -> None:
    """Stand-ins for the work of ``dem run`` and ``validate`` (the DEM run, the chain)."""
    import comparison.pipeline.validate
    import dem.runner

    monkeypatch.setattr(dem.runner, "run", fail_if_called("the DEM run"))
    monkeypatch.setattr(comparison.pipeline.validate, "validate", fail_if_called("validate"))


# ---------------------------------------------------------------------- scene names
@pytest.mark.parametrize("name", ["../../escaped", "/ABS", "a\nb", "x" * (MAX_NAME_LENGTH + 1), "..", ".",
                                  "with space", "a/b"])
def test_a_scene_name_that_is_not_one_plain_component_is_refused_at_load(name, tmp_path, capsys):
    name = str(tmp_path / "abs") if name == "/ABS" else name
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    f = scene_file(cwd, "s.toml", tiny_toml("x").replace('name = "x"', f"name = {json.dumps(name)}"))
    err = refused(["dem", "deck", f, "--out", cwd / "runs"], capsys)
    assert "s.toml: name: must be one plain file-name component" in err
    assert f"at most {MAX_NAME_LENGTH} characters" in err
    assert files(tmp_path) == ["a", "a/b", "a/b/s.toml"]


def test_a_file_name_used_as_the_scene_name_is_checked_too(tmp_path):
    f = scene_file(tmp_path, "my scene.toml", 'case = "BB"\nU = 1.0\n')
    with pytest.raises(ParameterError, match="its file's name is used: give name"):
        Scene.load(f)
    assert Scene.load(scene_file(tmp_path, "my-scene.toml", 'case = "BB"\nU = 1.0\n')).name == "my-scene"
    name = "a-b_c.d" + "x" * (MAX_NAME_LENGTH - 7)     # the longest name allowed
    assert Scene.load(scene_file(tmp_path, "s.toml", tiny_toml(name))).name == name


# ---------------------------------------------------------------------- files that cannot be read
@pytest.mark.parametrize("argv", [
    ["solve", "{scene}"],
    ["dem", "deck", "{scene}", "--out", "{tmp}/runs"],
    ["validate", "{scene}", "--out", "{tmp}/v"],
    ["sweep-dem", "{scene}", "--root", "{tmp}/v", "--out", "{tmp}/s"],
])
def test_a_scene_that_is_not_utf8_is_one_line_exit_2(argv, tmp_path, capsys, monkeypatch):
    no_work(monkeypatch)
    f = tmp_path / "bad.toml"
    f.write_bytes(NOT_UTF8)
    err = refused([a.format(scene=f, tmp=tmp_path) for a in argv], capsys)
    assert "scene: is not UTF-8 text (byte 0xff at offset 28)" in err
    assert files(tmp_path) == ["bad.toml"]


@pytest.mark.parametrize("argv", [
    ["simple-shear"],
    ["solve", "--case", "BB", "--U", "1"],
    ["validate", str(TINY), "--out", "{tmp}/v"],
    ["decompose", str(ROOT / "tests" / "data" / "comparison" / "run"), "--out", "{tmp}/d"],
])
def test_a_model_file_that_is_not_utf8_is_one_line_exit_2(argv, tmp_path, capsys, monkeypatch):
    no_work(monkeypatch)
    f = tmp_path / "model.toml"
    f.write_bytes(b'x = "\xff"\n')
    err = refused([a.format(tmp=tmp_path) for a in argv] + ["--model", f], capsys)
    assert "--model: is not UTF-8 text" in err
    assert files(tmp_path) == ["model.toml"]


def test_a_scene_path_that_is_a_folder_is_bad_input_as_a_model_folder_is(tmp_path, capsys):
    assert "scene: is a folder; give a scene TOML file" in refused(["solve", tmp_path], capsys)
    assert "--model: is a folder" in refused(["solve", "--case", "BB", "--U", "1", "--model", tmp_path], capsys)


# ---------------------------------------------------------------------- flags refused where parsed
@pytest.mark.parametrize("launcher,why", [('mpirun "-np', "No closing quotation"), ("", "must name a command")])
def test_a_launcher_that_a_shell_cannot_split_is_refused(launcher, why, tmp_path, capsys, monkeypatch):
    no_work(monkeypatch)
    for argv in (["dem", "run", "--case", "BB", "--U", "1", "--H", "5", "--wall-area", "25", "--out", tmp_path / "r"],
                 ["validate", TINY, "--out", tmp_path / "v"]):
        err = refused(argv + ["--launcher", launcher], capsys)
        assert "--launcher must" in err and why in err
    assert files(tmp_path) == []


@pytest.mark.parametrize("points", ["0", "1", "-3", "10001"])
def test_paper_points_out_of_range_are_refused_before_any_folder(points, tmp_path, capsys, monkeypatch):
    import theory.figures

    monkeypatch.setattr(theory.figures, "write_paper", fail_if_called("paper"))
    err = refused(["paper", "--points", points, "--out", tmp_path / "p"], capsys)
    assert "--points must be an integer in [2, 10000]" in err
    assert files(tmp_path) == []


def test_a_sweep_longer_than_its_bound_is_refused(capsys, monkeypatch):
    import theory.solver

    monkeypatch.setattr(theory.solver, "sweep", fail_if_called("the sweep"))
    err = refused(["sweep", "--case", "EE", "--n", "100001"], capsys)
    assert "--n must be an integer in [2, 100000]" in err and "2 GB" in err
    assert "finite" in refused(["sweep", "--case", "EE", "--max", "inf"], capsys)


@pytest.mark.parametrize("argv,what", [
    (["simple-shear", "--nu", "nan"], "--nu: must lie in (0, nu_s"),
    (["simple-shear", "--I", "nan"], "--I: must be finite numbers > 0"),
    (["simple-shear", "--I", "0"], "--I: must be finite numbers > 0"),
])
def test_simple_shear_refuses_numbers_that_are_not_finite(argv, what, capsys):
    assert what in refused(argv, capsys)


@pytest.mark.parametrize("offset", ["nan", "100", "-0.1"])
def test_compare_refuses_a_wall_offset_out_of_range(offset, comparison_run, tmp_path, capsys):
    err = refused(["compare", comparison_run, "--wall-offset", offset, "--out", tmp_path / "c"], capsys)
    assert "--wall-offset: must" in err
    assert not (tmp_path / "c").exists()


# ---------------------------------------------------------------------- sizes and DEM numbers
def test_wall_area_and_sphere_count_are_bounded_with_their_reason():
    with pytest.raises(ParameterError, match=r"wall_area: must lie in \(0, 100000\] \(d\^2, to fit a machine "
                                             r"of 24 GiB and 2 cores"):
        Scene.from_params("BB", 1.0, H=0.5, dem={"wall_area": 2 * MAX_WALL_AREA})
    with pytest.raises(ParameterError, match=f"H \\* wall_area: must be at most {MAX_DEM_SPHERES} flowing spheres"):
        Scene.from_params("BB", 1.0, H=20.0, dem={"wall_area": MAX_WALL_AREA})
    # the largest run allowed is a scene
    assert Scene.from_params("BB", 1.0, H=10.0, dem={"wall_area": MAX_WALL_AREA}).dem.wall_area == MAX_WALL_AREA


def test_a_wall_area_override_is_checked_with_the_scene(tmp_path, capsys, monkeypatch):
    no_work(monkeypatch)
    err = refused(["validate", TINY, "--wall-area", "1e9", "--out", tmp_path / "v"], capsys)
    assert "dem-bb-tiny.toml[dem]: wall_area: must lie in (0, 100000]" in err
    # with H = 20, 1e5 d^2 is within the wall bound but not within the spheres' bound
    deep = scene_file(tmp_path, "deep.toml", tiny_toml("deep").replace("H = 5.0", "H = 20.0"))
    err = refused(["validate", deep, "--wall-area", "1e5", "--out", tmp_path / "v"], capsys)
    assert "deep.toml: H * wall_area: must be at most" in err
    assert files(tmp_path) == ["deep.toml"]


def test_a_theory_only_scene_run_with_default_walls_is_checked_for_size(tmp_path, capsys):
    err = refused(["dem", "deck", "--case", "BB", "--U", "1", "--H", "1e9", "--out", tmp_path / "r"], capsys)
    assert "H * wall_area: must be at most" in err
    assert files(tmp_path) == []


@pytest.mark.parametrize("table,what", [
    ("n_spheres = 1000000000", "n_spheres: must be at most 1000000 flowing spheres"),
    (f"seed = {MAX_SEED + 1}", f"seed: must be an integer in [1, {MAX_SEED}]"),
    ("timestep = 1.5", "timestep: must be >= 8"),
])
def test_ss_dem_numbers_that_lammps_would_refuse_or_never_finish_are_refused(table, what, tmp_path, capsys):
    f = scene_file(tmp_path, "ss.toml", f'name = "ss"\ncase = "SS"\nI = 0.1\n\n[dem]\n{table}\n')
    err = refused(["dem", "deck", f, "--out", tmp_path / "r"], capsys)
    assert f"ss.toml[dem]: {what}" in err
    assert files(tmp_path) == ["ss.toml"]


@pytest.mark.parametrize("flag,value,what", [
    ("--seed", "999999999999", "seed: must be an integer in [1, 2147483647]"),
    ("--timestep", "1.5", "timestep: must be >= 8"),
])
def test_bb_dem_numbers_that_lammps_would_refuse_are_refused(flag, value, what, tmp_path, capsys):
    err = refused(["dem", "deck", "--case", "BB", "--U", "1", "--H", "5", "--wall-area", "25", flag, value,
                   "--out", tmp_path / "r"], capsys)
    assert what in err
    assert files(tmp_path) == []
    assert Scene.from_params("BB", 1.0, dem={"seed": MAX_SEED, "timestep": 8.0}).seed == MAX_SEED


# ---------------------------------------------------------------------- run folders
def _ss_run(folder: Path) -> Path:
    """A finished SS run folder (scene, summary, a dump) as dem writes one."""
    scene = Scene.from_mapping({"case": "SS", "I": 0.1, "name": "ss"})
    folder.mkdir(parents=True)
    (folder / "scene.toml").write_text(scene.to_toml())
    (folder / "summary.json").write_text(json.dumps({"complete": True, "case": "SS", "scene_hash": scene.hash}))
    (folder / "production.dump").write_text("")
    return folder


@pytest.mark.parametrize("command", ["extract", "compare", "decompose", "bands"])
def test_an_ss_run_folder_is_refused_as_not_a_bb_run(command, tmp_path, capsys):
    run = _ss_run(tmp_path / "ss-run")
    err = refused([command, run, "--out", tmp_path / "out" / ("p.h5" if command == "extract" else "o")], capsys)
    assert f"RUN_DIR: is a run of case SS (homogeneous simple shear in a periodic box); {command} needs a BB run" \
        in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["extract", "compare", "bands"])
def test_a_bin_width_wider_than_a_quarter_of_the_gap_is_refused_before_binning(command, comparison_run, tmp_path,
                                                                                capsys):
    out = tmp_path / "out" / ("p.h5" if command == "extract" else "o")
    err = refused([command, comparison_run, "--bin-width", "1e6", "--out", out], capsys)
    assert "--bin-width: must be at most" in err and f"1/4 of the wall gap of {comparison_run.name} (" in err
    assert not (tmp_path / "out").exists()


def test_a_warning_of_a_library_is_one_line_without_its_source(monkeypatch, capsys):
    import numpy as np

    import comparison.cli.commands

    def warn(args):
        np.nanmean(np.array([]))
        return 0

    monkeypatch.setattr(comparison.cli.commands, "cmd_extract", warn)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert main(["extract", "x.dump"]) == 0
    assert capsys.readouterr().err == "shearband extract: warning: RuntimeWarning: Mean of empty slice\n"


def test_bands_of_runs_of_different_hold_up_is_refused_before_measuring(comparison_run, tmp_path, capsys,
                                                                        monkeypatch):
    import comparison.bb.bands

    other = tmp_path / "other"
    shutil.copytree(comparison_run, other)
    scene = Scene.load(other / "scene.toml")
    changed = Scene.from_mapping({**scene.to_dict(), "H": scene.H + 1.0})
    (other / "scene.toml").write_text(changed.to_toml())
    summary = json.loads((other / "summary.json").read_text())
    (other / "summary.json").write_text(json.dumps({**summary, "scene_hash": changed.hash}))
    monkeypatch.setattr(comparison.bb.bands, "measure_run", fail_if_called("the measurement"))
    err = refused(["bands", comparison_run, other, "--out", tmp_path / "b"], capsys)
    assert "must share H, psi and the material" in err
    assert not (tmp_path / "b").exists()


# ---------------------------------------------------------------------- slurm and sweep-dem
def sbatch_words(line: str) -> list[str]:
    """The words sbatch reads from an #SBATCH line, by the rules of ``_get_argument`` in SLURM's
    src/sbatch/opt.c: blanks split, quotes (' or ") group and are dropped, a backslash keeps the
    next character, an unquoted # ends the line."""
    words, word, quote, escape, started = [], "", "", False, False
    for ch in line:
        if escape:
            word, escape, started = word + ch, False, True
        elif ch == "\\":
            escape = True
        elif quote:
            if ch == quote:
                quote = ""
            else:
                word += ch
        elif ch in "'\"":
            quote, started = ch, True
        elif ch == "#":
            break
        elif ch.isspace():
            if started:
                words.append(word)
            word, started = "", False
        else:
            word, started = word + ch, True
    return words + ([word] if started else [])


def test_slurm_quotes_the_log_path_for_sbatch(tmp_path, capsys):
    out = tmp_path / 'a folder "with" # and \\ in it'
    assert main(["slurm", str(TINY), "--out", str(out)]) == 0
    capsys.readouterr()
    for script, log in (("array.sh", "%x-%A_%a.out"), ("gather.sh", "%x-%j.out")):
        (line,) = [ln for ln in (out / script).read_text().splitlines() if ln.startswith("#SBATCH --output=")]
        assert sbatch_words(line[len("#SBATCH "):]) == [f"--output={out}/logs/{log}"]


def test_slurm_applies_validates_checks_and_writes_nothing_when_refused(tmp_path, capsys):
    bad = scene_file(tmp_path, "wall1.toml", tiny_toml("wall1").replace("wall_area = 16.0", "wall_area = 1.0"))
    err = refused(["slurm", TINY, bad, "--out", tmp_path / "job"], capsys)
    assert err.startswith("shearband slurm: error: wall1.toml: wall_area: too small")
    err = refused(["slurm", TINY, "--out", tmp_path / "job", "--time", "00:00:00"], capsys)
    assert "--time" in err
    assert not (tmp_path / "job").exists()


def test_sweep_dem_checks_every_scene_file_before_the_first_runs(tmp_path, capsys, monkeypatch):
    import comparison.pipeline.sweeps

    monkeypatch.setattr(comparison.pipeline.sweeps, "run_sweep", fail_if_called("the sweep"))
    bad = scene_file(tmp_path, "wall1.toml", tiny_toml("other-name").replace("wall_area = 16.0", "wall_area = 1.0"))
    err = refused(["sweep-dem", TINY, bad, "--root", tmp_path / "v", "--out", tmp_path / "s"], capsys)
    assert err.startswith("shearband sweep-dem: error: wall1.toml: wall_area: too small")
    assert files(tmp_path) == ["wall1.toml"]


def test_a_bare_dump_refuses_a_bin_width_wider_than_a_quarter_of_its_box(comparison_run, tmp_path, capsys):
    import gzip

    work = tmp_path / "work"
    work.mkdir()
    with gzip.open(comparison_run / "production.dump.gz", "rb") as fh:
        (work / "bare.dump").write_bytes(fh.read())
    err = refused(["extract", work / "bare.dump", "--bin-width", "1e6", "--out", work / "out" / "p.h5"], capsys)
    assert "bin_width: must be at most" in err and "1/4 of the box along y of bare.dump" in err
    assert files(work) == ["bare.dump"]
