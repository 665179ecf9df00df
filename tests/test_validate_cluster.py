"""`shearband slurm`: the job-array script (golden files), what a task runs (the script executed
with stand-ins for srun, sbatch and shearband), the gather step, and bad input.  No LAMMPS."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from comparison.pipeline.cluster import render_array, render_gather, render_submit, write_slurm
from theory.errors import ParameterError
from theory.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "validate"
SHEARBAND = [sys.executable, "-m", "comparison.cli"]
ENTRIES = [("scenes/00-sweep-bb-h10-u0.5.toml", "results/sweep-bb-h10-u0.5-aaaaaaaaaaaa"),
           ("scenes/01-sweep-bb-h10-u1.toml", "results/sweep-bb-h10-u1-bbbbbbbbbbbb")]
GOLDEN_ROOT = "/scratch/me/sweep"


#: The srun script of test_array_script_srun_matches_golden_file is the mpirun golden file with
#: these lines (each found once) replaced: its own resources, queue and setup lines, and srun as
#: the launcher in place of mpirun with a hostfile.
SRUN_FOR_MPIRUN = [
    ("#SBATCH --ntasks=8\n", "#SBATCH --ntasks=4\n"),
    ("#SBATCH --time=1-00:00:00\n", "#SBATCH --time=01:30:00\n"),
    ("#SBATCH --account=granular\n", "#SBATCH --partition=short\n"),
    ('cd "$ROOT"\n', 'cd "$ROOT"\nmodule load lammps\nsource ~/venvs/shearband/bin/activate\n'),
    ('HOSTS="$ROOT/logs/hosts.${SLURM_ARRAY_JOB_ID:-0}_$i"\n'
     'srun -n "$n" hostname | sort > "$HOSTS"   # one line per rank of this allocation\n'
     'LAUNCHER="mpirun -np $n -hostfile $HOSTS"\n', 'LAUNCHER="srun -n $n"\n'),
]


def _srun_golden() -> str:
    text = (DATA / "array-mpirun.sh").read_text()
    for old, new in SRUN_FOR_MPIRUN:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def _srun_script() -> str:
    return render_array(ENTRIES, GOLDEN_ROOT, ntasks=4, time="01:30:00", partition="short",
                        setup=["module load lammps", "source ~/venvs/shearband/bin/activate"])


def test_array_script_srun_matches_golden_file():
    assert _srun_script() == _srun_golden()


def test_array_script_mpirun_gather_and_submit_match_golden_files():
    assert render_array(ENTRIES, GOLDEN_ROOT, ntasks=8, time="1-00:00:00", account="granular",
                        launcher="mpirun") == (DATA / "array-mpirun.sh").read_text()
    assert render_gather([r for _, r in ENTRIES], GOLDEN_ROOT, partition="short") == (DATA / "gather.sh").read_text()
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


@pytest.fixture
def sweep_dir(tmp_path):
    out = tmp_path / "sweep"
    files = write_slurm([ROOT / "inputs" / "validate-bb-small.toml", ROOT / "inputs" / "sweep-bb-h10-u0.5.toml"],
                        out, ntasks=3, time="00:20:00", partition="debug", setup=["export FROM_SETUP=yes"])
    bindir = tmp_path / "bin"
    bindir.mkdir()
    log = tmp_path / "calls.txt"
    # stand-ins: each records its arguments, one per line, and a separator
    record = f'for a in "$@"; do printf "%s\\n" "$a" >> {log}; done; echo "--END $(basename $0) FROM_SETUP=${{FROM_SETUP:-}}" >> {log}\n'
    _fake(bindir, "shearband", record)
    _fake(bindir, "sbatch", record + 'echo "4242;cluster"\n')
    _fake(bindir, "srun", record + 'for k in $(seq 1 "$2"); do echo node$(( (k - 1) % 2 + 1 )); done\n')
    env = {**os.environ, "PATH": f"{bindir}:{os.environ['PATH']}"}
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
    assert "#SBATCH --array=0-1" in text and "#SBATCH --ntasks=3" in text and "#SBATCH --partition=debug" in text
    assert os.access(out / "array.sh", os.X_OK)


def test_array_task_runs_validate_on_its_own_scene_with_srun(sweep_dir):
    out, _, env, log = sweep_dir
    env = {**env, "SLURM_ARRAY_TASK_ID": "1", "SLURM_NTASKS": "3", "SLURM_ARRAY_JOB_ID": "77"}
    _, (call,) = _bash_ok(out / "array.sh", env, log, cwd="/")
    scene = Scene.load(ROOT / "inputs" / "sweep-bb-h10-u0.5.toml")
    assert call == ["shearband", "FROM_SETUP=yes", "validate", "scenes/01-sweep-bb-h10-u0.5.toml", "--out",
                    f"results/sweep-bb-h10-u0.5-{scene.short_hash}", "--np", "3", "--launcher", "srun -n 3",
                    "--no-progress"]


def test_array_task_with_mpirun_writes_a_host_file_of_one_line_per_rank(tmp_path, sweep_dir):
    out, _, env, log = sweep_dir
    write_slurm([ROOT / "inputs" / "validate-bb-small.toml"], out, ntasks=3, launcher="mpirun")
    env = {**env, "SLURM_ARRAY_TASK_ID": "0", "SLURM_NTASKS": "3", "SLURM_ARRAY_JOB_ID": "77"}
    _, (srun, shearband) = _bash_ok(out / "array.sh", env, log, cwd="/")
    assert srun[0] == "srun" and srun[2:] == ["-n", "3", "hostname"]
    hosts = out / "logs" / "hosts.77_0"
    assert hosts.read_text().split() == ["node1", "node1", "node2"]
    assert shearband[shearband.index("--launcher") + 1] == f"mpirun -np 3 -hostfile {hosts}"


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
    p = subprocess.run(SHEARBAND + ["slurm", "inputs/validate-bb-small.toml", "--out", str(tmp_path / "s"),
                                    "--ntasks", "16", "--time", "04:00:00"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "#SBATCH --ntasks=16" in (tmp_path / "s" / "array.sh").read_text()
    assert "submit.sh" in p.stderr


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
