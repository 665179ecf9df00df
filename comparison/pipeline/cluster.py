"""A sweep handed to a cluster: a SLURM job array, one task per scene, and a gather step.

:func:`write_slurm` lays out a folder that runs as it is on the cluster::

    OUT/scenes/NN-<name>.toml   the scenes, frozen (their hash names the report folders)
    OUT/array.sh                the job array: task i validates scene i with its own MPI launcher
    OUT/gather.sh               one small job after the array: ``shearband gather`` of every task
    OUT/submit.sh               submits both (``sbatch --parsable``, then ``--dependency=afterany``)
    OUT/results/<name>-<hash>/  each task's report folder (written by the task)
    OUT/gathered/               sweep.md, sweep.json, sweep.png (written by the gather job)
    OUT/logs/                   SLURM's output of each task

The launcher of each task is ``srun -n $SLURM_NTASKS`` (the default) or ``mpirun -np
$SLURM_NTASKS -hostfile HOSTS`` with a host file listing one line per rank of the allocation
(``srun hostname``), for an MPI that SLURM does not launch itself.  A task that is run again
resumes: ``shearband validate`` skips what its report folder already holds, and the DEM run
resumes from its last restart file.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

from theory.errors import ParameterError

LAUNCHERS = ("srun", "mpirun")
_TIME = re.compile(r"^(?:(\d+)-)?(\d{1,3}):([0-5]\d):([0-5]\d)$")
_NAME = re.compile(r"[^A-Za-z0-9._-]+")


def check_time(value: str) -> str:
    """A SLURM time limit ``[D-]HH:MM:SS``."""
    m = _TIME.match(str(value))
    if not m or (m.group(1) is None and int(m.group(2)) == 0 and int(m.group(3)) == 0 and int(m.group(4)) == 0):
        raise ParameterError("--time", value, "must be a SLURM time limit [D-]HH:MM:SS, more than zero")
    return str(value)


def _check_word(name: str, value):
    if value is not None and (not value or re.search(r"\s|['\"$`\\;]", value)):
        raise ParameterError(name, value, "must be one word without quotes, spaces or shell characters")


def sbatch_word(text: str) -> str:
    """``text`` as one word of an ``#SBATCH`` line.  sbatch splits those lines at blanks itself
    (``_get_argument`` in its ``opt.c``): quotes group a word and are dropped, a backslash keeps
    the next character as it is, and an unquoted ``#`` ends the line; so a word with anything but
    plain characters goes in double quotes, its backslashes and double quotes escaped."""
    if re.fullmatch(r"[A-Za-z0-9_./%:=+,@-]+", text):
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _head(comments, sbatch, partition, account) -> list[str]:
    """The first lines of a batch script: its comments, its #SBATCH options, strict mode."""
    L = ["#!/bin/bash", *comments, *[f"#SBATCH {o}" for o in sbatch]]
    L += [f"#SBATCH --{k}={v}" for k, v in (("partition", partition), ("account", account)) if v]
    return L + ["set -euo pipefail"]


def render_array(entries, root: str, *, ntasks: int = 4, time: str = "02:00:00", partition: str | None = None,
                 account: str | None = None, launcher: str = "srun", setup=(), job_name: str = "shearband",
                 simple_shear: bool = False) -> str:
    """The job-array script.  ``entries``: (scene file, report folder) pairs relative to ``root``."""
    if launcher not in LAUNCHERS:
        raise ParameterError("--launcher", launcher, f"must be one of {', '.join(LAUNCHERS)}")
    if isinstance(ntasks, bool) or not isinstance(ntasks, int) or ntasks < 1:
        raise ParameterError("--ntasks", ntasks, "must be a positive integer (MPI ranks per scene)")
    check_time(time)
    _check_word("--partition", partition)
    _check_word("--account", account)
    entries = list(entries)
    if not entries:
        raise ParameterError("scenes", None, "give at least one scene")
    q = shlex.quote
    L = _head(["# Written by `shearband slurm`: one array task per scene, each its own MPI run of",
               "# `shearband validate` (theory, deck, DEM run, extraction, comparison, report).",
               "# Submit with submit.sh (it also queues gather.sh to run after every task)."],
              [f"--job-name={job_name}", f"--array=0-{len(entries) - 1}", f"--ntasks={ntasks}", "--cpus-per-task=1",
               f"--time={time}", "--output=" + sbatch_word(f"{root}/logs/%x-%A_%a.out")], partition, account)
    L += ["", f"ROOT={q(root)}", "SCENES=("]
    L += [f"  {q(s)}" for s, _ in entries]
    L += [")", "REPORTS=("]
    L += [f"  {q(r)}" for _, r in entries]
    L += [")", "", 'i="${SLURM_ARRAY_TASK_ID:?run this script with sbatch (it is a job array)}"',
          'n="${SLURM_NTASKS:?no SLURM_NTASKS: run this script with sbatch}"', 'cd "$ROOT"']
    L += list(setup)
    L += ["export OMP_NUM_THREADS=1"]
    if launcher == "srun":
        L += ['LAUNCHER="srun -n $n"']
    else:
        L += ['HOSTS="$ROOT/logs/hosts.${SLURM_ARRAY_JOB_ID:-0}_$i"',
              'srun -n "$n" hostname | sort > "$HOSTS"   # one line per rank of this allocation',
              'LAUNCHER="mpirun -np $n -hostfile $HOSTS"']
    L += ['echo "task $i: ${SCENES[$i]} -> ${REPORTS[$i]} with $LAUNCHER"']
    if simple_shear:  # SS scenes: the DEM run is the result (the calibration reads the run folders)
        L += ['exec shearband dem run "${SCENES[$i]}" --out "${REPORTS[$i]}" --exact-out --np "$n" '
              '--launcher "$LAUNCHER" --no-progress']
    else:
        L += ['exec shearband validate "${SCENES[$i]}" --out "${REPORTS[$i]}" --np "$n" --launcher "$LAUNCHER" '
              '--no-progress']
    return "\n".join(L) + "\n"


def render_gather(reports, root: str, *, time: str = "00:30:00", partition: str | None = None,
                  account: str | None = None, setup=(), job_name: str = "shearband-gather") -> str:
    q = shlex.quote
    L = _head(["# Written by `shearband slurm`: gathers the array's report folders into one table and figure."],
              [f"--job-name={job_name}", "--ntasks=1", f"--time={time}",
               "--output=" + sbatch_word(f"{root}/logs/%x-%j.out")],
              partition, account)
    L += [f"cd {q(root)}"] + list(setup)
    L += ["shearband gather --allow-missing --out gathered \\"]
    L += [f"  {q(r)} \\" for r in reports[:-1]] + [f"  {q(reports[-1])}"]
    return "\n".join(L) + "\n"


def render_submit(root: str) -> str:
    q = shlex.quote
    return "\n".join([
        "#!/bin/bash",
        "# Written by `shearband slurm`: queue the array, then the gather step after all its tasks.",
        "set -euo pipefail",
        f"cd {q(root)}",
        "mkdir -p logs",
        "array=$(sbatch --parsable array.sh)",
        'array="${array%%;*}"   # --parsable prints JOBID[;CLUSTER]',
        'gather=$(sbatch --parsable --dependency="afterany:$array" gather.sh)',
        'echo "array job $array (one task per scene), gather job ${gather%%;*} after it"',
        'echo "results: $PWD/results/*/report.md; gathered: $PWD/gathered/sweep.md"',
    ]) + "\n"


def write_slurm(scene_paths, out, *, partition=None, ntasks: int = 4, time: str = "02:00:00", launcher="srun",
                setup=(), account=None) -> list[Path]:
    """Write scenes/, array.sh, gather.sh and submit.sh into ``out``; return their paths."""
    from theory.scene import Scene

    from theory.fileio import atomic_write, make_folder

    from .validate import check_scene

    scenes = [Scene.load(p) for p in scene_paths]     # every scene checked before anything is written
    if not scenes:
        raise ParameterError("scenes", None, "give at least one scene")
    simple_shear = scenes[0].case == "SS"
    for s, p in zip(scenes, scene_paths):
        if (s.case == "SS") != simple_shear:
            raise ParameterError("scene", str(p), "a job array is all SS scenes or all BB scenes")
        if s.dem is None or s.case not in ("BB", "SS"):
            raise ParameterError("scene", str(p), "needs a [dem] table and case BB or SS (the DEM runs those)")
        if s.case == "BB":
            check_scene(s, Path(p).name)   # what each task's validate checks first
    hashes = {}
    for s, p in zip(scenes, scene_paths):
        if s.hash in hashes:
            raise ParameterError("scene", str(p), f"is the same scene as {hashes[s.hash]}")
        hashes[s.hash] = str(p)
    for line in setup:
        if "\n" in line:
            raise ParameterError("--setup", line, "must be one line")
    out = Path(out).resolve()
    if "\n" in str(out) or "\r" in str(out):
        raise ParameterError("--out", str(out), "must not hold a line break (the scripts name the folder)")
    entries, tomls = [], {}
    for k, s in enumerate(scenes):
        label = _NAME.sub("_", s.name or s.case)
        sf = Path("scenes") / f"{k:02d}-{label}.toml"
        tomls[sf] = s.to_toml()
        entries.append((str(sf), str(Path("results") / f"{label}-{s.short_hash}")))
    root = str(out)
    # the scripts are rendered (and their options checked) before anything is written
    scripts = {"array.sh": render_array(entries, root, ntasks=ntasks, time=time, partition=partition,
                                        account=account, launcher=launcher, setup=setup,
                                        simple_shear=simple_shear),
               "gather.sh": render_gather([r for _, r in entries], root, partition=partition, account=account,
                                          setup=setup),
               "submit.sh": render_submit(root)}
    for sub in ("scenes", "logs", "results"):
        make_folder(out / sub)
    files = []
    for sf, text in tomls.items():
        atomic_write(out / sf, text)
        files.append(out / sf)
    for name, text in scripts.items():
        atomic_write(out / name, text)
        os.chmod(out / name, 0o755)
        files.append(out / name)
    return files
