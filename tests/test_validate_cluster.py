"""`shearband slurm`: the job-array script (golden files), what a task runs (the script executed
with stand-ins for srun, sbatch and shearband), the gather step, the executables the scripts name,
the partition check (a stand-in for sinfo), and bad input.  No LAMMPS (tests/test_slurm_real.py
runs the scripts on a real SLURM)."""

from __future__ import annotations

import contextlib
import io
import os
import stat
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from comparison.pipeline.cluster import render_array, render_gather, render_submit, write_slurm
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "validate"
SHEARBAND = [sys.executable, "-m", "comparison.cli.main"]
ENTRIES = [("scenes/00-sweep-bb-h10-u0.5.toml", "results/sweep-bb-h10-u0.5-aaaaaaaaaaaa"),
           ("scenes/01-sweep-bb-h10-u1.toml", "results/sweep-bb-h10-u1-bbbbbbbbbbbb")]
GOLDEN_ROOT = "/scratch/me/sweep"
GOLDEN_BIN = "/home/me/shearband/.venv/bin/"
EXE = {"shearband": GOLDEN_BIN + "shearband", "lmp": GOLDEN_BIN + "lmp"}


#: The srun script of test_array_script_srun_matches_golden_file is the mpirun golden file with
#: these lines (each found once) replaced: its own resources, queue and setup lines, the lmp of
#: the module, and srun with MPICH's plugin (and MPICH's shared memory off) as the launcher in
#: place of mpirun with a hostfile.
SRUN_FOR_MPIRUN = [
    ("#SBATCH --ntasks=8\n", "#SBATCH --ntasks=4\n"),
    ("#SBATCH --time=1-00:00:00\n", "#SBATCH --time=01:30:00\n"),
    ("#SBATCH --account=granular\n", "#SBATCH --partition=short\n"),
    (f"LMP={GOLDEN_BIN}lmp\n", "LMP=lmp\n"),
    ('cd "$ROOT"\n', 'cd "$ROOT"\nmodule load lammps\nsource ~/venvs/shearband/bin/activate\n'),
    ('HOSTS="$ROOT/logs/hosts.${SLURM_ARRAY_JOB_ID:-0}_$i"\n'
     'srun -n "$n" hostname | sort > "$HOSTS"   # one line per rank of this allocation\n'
     f'LAUNCHER="{GOLDEN_BIN}mpirun -np $n -hostfile $HOSTS"\n',
     ("# MPICH names its start-up shared memory (/dev/shm/mpich_shm_*) after srun's job and step id;\n"
      "# a killed launch leaves the file, and a later job of the same id fails in MPI_Init on it.\n"
      "# MPIR_CVAR_NOLOCAL=1 keeps MPICH from making it (the ranks talk through UCX's shared memory).\n"
      'export MPIR_CVAR_NOLOCAL="${MPIR_CVAR_NOLOCAL:-1}"\n'
      'LAUNCHER="srun --mpi=pmi2 --kill-on-bad-exit=1 -n $n"\n')),
]


def _srun_golden() -> str:
    text = (DATA / "array-mpirun.sh").read_text()
    for old, new in SRUN_FOR_MPIRUN:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def _srun_script() -> str:
    return render_array(ENTRIES, GOLDEN_ROOT, shearband=EXE["shearband"], lmp="lmp", ntasks=4, time="01:30:00",
                        partition="short", launcher="srun",
                        setup=["module load lammps", "source ~/venvs/shearband/bin/activate"])


def test_array_script_srun_matches_golden_file():
    assert _srun_script() == _srun_golden()


def test_array_script_mpirun_gather_and_submit_match_golden_files():
    assert render_array(ENTRIES, GOLDEN_ROOT, **EXE, mpirun=GOLDEN_BIN + "mpirun", ntasks=8, time="1-00:00:00",
                        account="granular") == (DATA / "array-mpirun.sh").read_text()   # the default launcher
    assert render_gather([r for _, r in ENTRIES], GOLDEN_ROOT, shearband=EXE["shearband"],
                         partition="short") == (DATA / "gather.sh").read_text()
    assert render_submit(GOLDEN_ROOT) == (DATA / "submit.sh").read_text()


def test_generated_scripts_are_valid_bash(tmp_path):
    (tmp_path / "array-srun.sh").write_text(_srun_golden())
    for path in (tmp_path / "array-srun.sh", DATA / "array-mpirun.sh", DATA / "gather.sh", DATA / "submit.sh"):
        p = subprocess.run(["bash", "-n", str(path)], capture_output=True, text=True)
        assert p.returncode == 0, (path.name, p.stderr)


def _fake(bindir: Path, name: str, body: str) -> None:
    f = bindir / name
    f.write_text("#!/bin/bash\n" + body)
    f.chmod(f.stat().st_mode | stat.S_IXUSR)


SINFO = 'echo "debug* 0/2/0/2"; echo "big 16/48/0/64"\n'   # the default partition (*) and another


@pytest.fixture
def sweep_dir(tmp_path, monkeypatch):
    """The scripts of two scenes, written by the environment of the stand-ins in bin/ (shearband,
    lmp and mpirun there, as in a virtual environment's bin/); a PATH with sbatch, srun and a
    sinfo that lists a partition of 64 CPUs in front."""
    import comparison.pipeline.cluster

    bindir = tmp_path / "bin"
    bindir.mkdir()
    log = tmp_path / "calls.txt"
    # stand-ins: each records its arguments, one per line, and a separator
    record = f'for a in "$@"; do printf "%s\\n" "$a" >> {log}; done; echo "--END $(basename $0) FROM_SETUP=${{FROM_SETUP:-}}" >> {log}\n'
    for name in ("shearband", "lmp", "mpirun"):
        _fake(bindir, name, record)
    _fake(bindir, "sbatch", record + 'echo "4242;cluster"\n')
    _fake(bindir, "srun", record + 'for k in $(seq 1 "$2"); do echo node$(( (k - 1) % 2 + 1 )); done\n')
    _fake(bindir, "sinfo", SINFO)
    path = f"{bindir}:{os.environ['PATH']}"
    monkeypatch.setenv("PATH", path)
    monkeypatch.delenv("SHEARBAND_LMP", raising=False)
    monkeypatch.setattr(comparison.pipeline.cluster, "find_executable", lambda name: str(bindir / name))
    out = tmp_path / "sweep"
    files = write_slurm([ROOT / "inputs" / "validate-bb-small.toml", ROOT / "inputs" / "sweep-bb-h10-u0.5.toml"],
                        out, ntasks=3, time="00:20:00", partition="big", setup=["export FROM_SETUP=yes"], launcher="srun",
                        say=lambda line: None)
    # the jobs: SLURM's environment, without the environment's bin/ on PATH
    env = {**os.environ, "PATH": f"{bindir / 'slurm'}:/usr/bin:/bin"}
    (bindir / "slurm").mkdir()
    for name in ("sbatch", "srun"):
        (bindir / "slurm" / name).symlink_to(bindir / name)
    return out, files, env, log


def _calls(log: Path) -> list[list[str]]:
    calls, cur = [], []
    for line in log.read_text().splitlines():
        if line.startswith("--END "):
            calls.append([line.split()[1], line.split()[2]] + cur)
            cur = []
        else:
            cur.append(line)
    return calls


def _bash(script: Path, env: dict, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(script)], capture_output=True, text=True, env=env, cwd=cwd)


def _bash_ok(script: Path, env: dict, log: Path, cwd=None):
    """Run ``script`` as :func:`_bash` does, assert that it exits 0; return it and the calls it made."""
    p = _bash(script, env, cwd)
    assert p.returncode == 0, p.stderr
    return p, _calls(log)


def test_write_slurm_lays_out_frozen_scenes_and_scripts(sweep_dir):
    out, files, _, _ = sweep_dir
    names = sorted(p.name for p in files)
    assert names == ["00-validate-bb-small.toml", "01-sweep-bb-h10-u0.5.toml", "array.sh", "gather.sh", "submit.sh"]
    for k, src in enumerate(["validate-bb-small.toml", "sweep-bb-h10-u0.5.toml"]):
        frozen = Scene.load(next((out / "scenes").glob(f"{k:02d}-*.toml")))
        assert frozen.hash == Scene.load(ROOT / "inputs" / src).hash
    text = (out / "array.sh").read_text()
    assert "#SBATCH --array=0-1" in text and "#SBATCH --ntasks=3" in text and "#SBATCH --partition=big" in text
    assert os.access(out / "array.sh", os.X_OK)


def test_array_task_runs_validate_on_its_own_scene_with_srun(sweep_dir):
    out, _, env, log = sweep_dir
    env = {**env, "SLURM_ARRAY_TASK_ID": "1", "SLURM_NTASKS": "3", "SLURM_ARRAY_JOB_ID": "77"}
    _, (call,) = _bash_ok(out / "array.sh", env, log, cwd="/")
    scene = Scene.load(ROOT / "inputs" / "sweep-bb-h10-u0.5.toml")
    lmp = str(out.parent / "bin" / "lmp")
    assert call == ["shearband", "FROM_SETUP=yes", "validate", "scenes/01-sweep-bb-h10-u0.5.toml", "--out",
                    f"results/sweep-bb-h10-u0.5-{scene.short_hash}", "--np", "3", "--launcher",
                    "srun --mpi=pmi2 --kill-on-bad-exit=1 -n 3", "--lmp", lmp]


def test_array_task_with_mpirun_writes_a_host_file_of_one_line_per_rank(tmp_path, sweep_dir):
    out, _, env, log = sweep_dir
    write_slurm([ROOT / "inputs" / "validate-bb-small.toml"], out, ntasks=3, partition="big",   # the default: mpirun
                say=lambda line: None)
    env = {**env, "SLURM_ARRAY_TASK_ID": "0", "SLURM_NTASKS": "3", "SLURM_ARRAY_JOB_ID": "77"}
    _, (srun, shearband) = _bash_ok(out / "array.sh", env, log, cwd="/")
    assert srun[0] == "srun" and srun[2:] == ["-n", "3", "hostname"]
    hosts = out / "logs" / "hosts.77_0"
    assert hosts.read_text().split() == ["node1", "node1", "node2"]
    mpirun = out.parent / "bin" / "mpirun"   # the one beside the lmp
    assert shearband[shearband.index("--launcher") + 1] == f"{mpirun} -np 3 -hostfile {hosts}"


def test_array_script_outside_slurm_says_so(sweep_dir):
    out, _, env, log = sweep_dir
    env = {k: v for k, v in env.items() if not k.startswith("SLURM")}
    p = _bash(out / "array.sh", env)
    assert p.returncode != 0 and "sbatch" in p.stderr
    assert not log.exists()


def test_submit_queues_gather_after_the_whole_array(sweep_dir):
    out, _, env, log = sweep_dir
    p, (first, second) = _bash_ok(out / "submit.sh", env, log)
    assert first[2:] == ["--parsable", "array.sh"]
    assert second[2:] == ["--parsable", "--dependency=afterany:4242", "gather.sh"]
    assert "array job 4242" in p.stdout


def test_gather_step_names_every_task_folder(sweep_dir):
    out, _, env, log = sweep_dir
    _, (call,) = _bash_ok(out / "gather.sh", env, log)
    scenes = [Scene.load(ROOT / "inputs" / n) for n in ("validate-bb-small.toml", "sweep-bb-h10-u0.5.toml")]
    assert call[2:] == ["gather", "--allow-missing", "--out", "gathered"] + \
        [f"results/{s.name}-{s.short_hash}" for s in scenes]


def test_cli_writes_the_folder(tmp_path):
    p = _slurm_cli(tmp_path, SINFO, "--partition", "big", "--ntasks", "16", "--time", "04:00:00")
    assert p.returncode == 0, p.stderr
    assert "#SBATCH --ntasks=16" in (tmp_path / "s" / "array.sh").read_text()
    assert "submit.sh" in p.stderr and "the jobs run " in p.stderr


@pytest.mark.parametrize("argv, word", [
    (["--time", "2h"], "--time"),
    (["--time", "00:00:00"], "--time"),
    (["--ntasks", "0"], "--ntasks"),
    (["--partition", "a b"], "--partition"),
])
def test_bad_options_are_one_line_naming_them(argv, word, tmp_path):
    p = subprocess.run(SHEARBAND + ["slurm", "inputs/validate-bb-small.toml", "--out", str(tmp_path / "s")] + argv,
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and word in p.stderr, p.stderr


def test_theory_only_or_repeated_scenes_are_refused_before_writing(tmp_path):
    with pytest.raises(ParameterError, match="dem"):
        write_slurm([ROOT / "inputs" / "paper-bb-h10.toml"], tmp_path / "a")
    with pytest.raises(ParameterError, match="same scene"):
        write_slurm([ROOT / "inputs" / "validate-bb-small.toml"] * 2, tmp_path / "b")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


# ---------------------------------------------------------------------- the executables the scripts run
@pytest.mark.dem   # finds the environment's lmp
def test_scripts_name_this_environments_shearband_and_lmp_by_absolute_path(tmp_path, monkeypatch):
    monkeypatch.delenv("SHEARBAND_LMP", raising=False)
    monkeypatch.setenv("PATH", "/usr/bin:/bin")   # sinfo (if any) cannot reach a cluster here: not checked
    write_slurm([ROOT / "inputs" / "dem-bb-tiny.toml"], tmp_path / "s", say=lambda line: None)
    here = Path(sys.executable).parent            # the environment's bin/, as README's .venv/bin/shearband
    array = (tmp_path / "s" / "array.sh").read_text()
    assert f"\nSHEARBAND={here / 'shearband'}\n" in array and f"\nLMP={here / 'lmp'}\n" in array
    assert (tmp_path / "s" / "gather.sh").read_text().count(f"\n{here / 'shearband'} gather ") == 1
    assert os.access(here / "shearband", os.X_OK) and os.access(here / "lmp", os.X_OK)


@pytest.mark.parametrize("flag, env, expect", [
    ("lmp", None, "lmp"),                      # a name: the job's PATH (module load lammps) finds it
    ("bin/lmp_mpi", "lmp", "ABS/bin/lmp_mpi"),  # a path, made absolute; --lmp wins over the variable
    (None, "lmp_serial", "lmp_serial"),        # $SHEARBAND_LMP without --lmp
])
def test_lmp_of_the_jobs_is_chosen_by_flag_then_variable(flag, env, expect, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    if env is None:
        monkeypatch.delenv("SHEARBAND_LMP", raising=False)
    else:
        monkeypatch.setenv("SHEARBAND_LMP", env)
    write_slurm([ROOT / "inputs" / "dem-bb-tiny.toml"], "s", lmp=flag, say=lambda line: None)
    assert f"\nLMP={expect.replace('ABS', str(tmp_path))}\n" in (tmp_path / "s" / "array.sh").read_text()


@pytest.mark.dem   # finds the environment's lmp
def test_find_lmp_precedence_and_refusal(tmp_path, monkeypatch):
    from dem.process import find_lmp

    for name in ("mine", "theirs"):
        _fake(tmp_path, name, "exit 0\n")
    monkeypatch.setenv("SHEARBAND_LMP", str(tmp_path / "theirs"))
    assert find_lmp(str(tmp_path / "mine")) == str(tmp_path / "mine")
    assert find_lmp() == str(tmp_path / "theirs")
    monkeypatch.delenv("SHEARBAND_LMP")
    assert find_lmp() == str(Path(sys.executable).parent / "lmp")   # the environment's
    monkeypatch.setenv("SHEARBAND_LMP", str(tmp_path / "nothing"))
    with pytest.raises(ParameterError, match="SHEARBAND_LMP"):
        find_lmp()


@pytest.mark.dem   # the refusal is checked beside the environment's lmp
@pytest.mark.parametrize("cmd, by", [(["dem", "run"], "--lmp"), (["validate"], "--lmp"),
                                     (["validate"], "SHEARBAND_LMP")])
def test_a_missing_lmp_is_refused_before_any_work(cmd, by, tmp_path, capsys, monkeypatch):
    from comparison.cli.main import main

    argv = cmd + [str(ROOT / "inputs" / "dem-bb-tiny.toml"), "--out", str(tmp_path / "o")]
    if by == "--lmp":
        argv += ["--lmp", str(tmp_path / "no-lmp")]
    else:
        monkeypatch.setenv(by, str(tmp_path / "no-lmp"))
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and by in err[0] and "no-lmp" in err[0], err
    assert not any(tmp_path.rglob("deck.in")) and not any(tmp_path.rglob("state.json"))


# ---------------------------------------------------------------------- one run of the ranks asked
def test_ranks_asked_are_read_from_the_launcher():
    from dem.process import ranks_asked

    assert ranks_asked(1, ["srun", "--mpi=pmi2", "-n", "4"]) == 4
    assert ranks_asked(1, ["mpirun", "-np", "3", "-hostfile", "h"]) == 3
    assert ranks_asked(2, ["srun", "--ntasks=8"]) == 8
    assert ranks_asked(2, ["/x/mpirun", "-np", "2"]) == 2
    assert ranks_asked(5, ["srun"]) == 5


def test_two_one_rank_runs_in_one_folder_are_a_launch_failure(tmp_path):
    from theory.kit.errors import RankError
    from dem.process import check_ranks

    grid = "  {} by {} by {} MPI processor grid\n"
    (tmp_path / "log.lammps").write_text("LAMMPS (22 Jul 2025)\n" + grid.format(1, 1, 1) + grid.format(1, 1, 1))
    with pytest.raises(RankError) as err:
        check_ranks(tmp_path, 2, ["srun", "-n", "2"])
    msg = str(err.value)
    assert err.value.exit_code == 1 and "\n" not in msg
    assert "'srun -n 2'" in msg and "2 run(s)" in msg and "1 by 1 by 1, 1 by 1 by 1" in msg and "--mpi=pmi2" in msg
    (tmp_path / "log.lammps").write_text(grid.format(1, 1, 2) + grid.format(1, 1, 2))   # read_data, read_restart
    assert check_ranks(tmp_path, 2, ["srun", "--mpi=pmi2", "-n", "2"]) is True
    (tmp_path / "log.lammps").write_text("LAMMPS (22 Jul 2025)\n")
    assert check_ranks(tmp_path, 2, ["srun", "-n", "2"]) is False   # no grid yet



def test_a_folder_that_two_runs_wrote_keeps_no_restart(tmp_path):
    """The run's rank check (dem.runner._check_ranks): the restart files the one-rank runs wrote go."""
    from dem.runfolder import RunFolder
    from dem.runner import _check_ranks
    from theory.kit.errors import RankError

    grid = "  1 by 1 by 1 MPI processor grid\n"
    (tmp_path / "log.lammps").write_text("LAMMPS (22 Jul 2025)\n" + grid + grid)
    (tmp_path / "restart").mkdir()
    (tmp_path / "restart" / "step.1000.restart").write_bytes(b"x")
    (tmp_path / "restart" / "index.txt").write_text("SHEARBAND restart 1000 prep n=1\n")
    rf = RunFolder(tmp_path)
    assert [r.step for r in rf.restarts()] == [1000]
    with pytest.raises(RankError):
        _check_ranks(rf, 2, ["srun", "-n", "2"])
    assert not (tmp_path / "restart" / "step.1000.restart").exists() and rf.restarts() == []


# ---------------------------------------------------------------------- the partition holds the request
def _slurm_cli(tmp_path, sinfo_body, *argv):
    """``shearband slurm`` of the tiny scene in this process, with only a stand-in sinfo (if any)
    on PATH: (exit code, stderr)."""
    from comparison.cli.main import main

    bindir = tmp_path / "bin"
    bindir.mkdir(exist_ok=True)
    if sinfo_body is not None:
        _fake(bindir, "sinfo", sinfo_body)
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stderr(io.StringIO()) as err, \
            contextlib.redirect_stdout(io.StringIO()):
        mp.setenv("PATH", str(bindir))
        rc = main(["slurm", str(ROOT / "inputs" / "dem-bb-tiny.toml"), "--out", str(tmp_path / "s"), *argv])
    return SimpleNamespace(returncode=rc, stderr=err.getvalue())


def test_more_ranks_than_the_partition_has_are_refused_before_writing(tmp_path):
    p = _slurm_cli(tmp_path, SINFO)                        # the default --ntasks 4, the default partition of 2
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "--ntasks" in p.stderr and "at most 2" in p.stderr and "debug" in p.stderr
    assert not (tmp_path / "s").exists()
    p = _slurm_cli(tmp_path, SINFO, "--partition", "nope")
    assert p.returncode == 2 and "nope" in p.stderr and "big, debug" in p.stderr and not (tmp_path / "s").exists()
    p = _slurm_cli(tmp_path, SINFO, "--partition", "big", "--ntasks", "64")
    assert p.returncode == 0 and "#SBATCH --ntasks=64" in (tmp_path / "s" / "array.sh").read_text(), p.stderr


@pytest.mark.parametrize("sinfo, why", [(None, "no sinfo on PATH"),
                                        ('echo "sinfo: error: Unable to contact slurm controller" >&2; exit 1\n',
                                         "Unable to contact slurm controller")])
def test_without_an_answer_from_slurm_the_scripts_are_written_and_it_says_so(sinfo, why, tmp_path):
    p = _slurm_cli(tmp_path, sinfo, "--ntasks", "16")
    assert p.returncode == 0, p.stderr
    assert "--ntasks 16 not checked against the partition" in p.stderr and why in p.stderr
    assert "#SBATCH --ntasks=16" in (tmp_path / "s" / "array.sh").read_text()
