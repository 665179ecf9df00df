"""A sweep handed to a cluster: a SLURM job array, one task per scene, and a gather step.

:func:`write_slurm` lays out a folder that runs as it is on the cluster::

    OUT/scenes/NN-<name>.toml   the scenes, frozen (their hash names the report folders)
    OUT/array.sh                the job array: task i validates scene i with its own MPI launcher
    OUT/gather.sh               one small job after the array: ``shearband gather`` of every task
    OUT/submit.sh               submits both (``sbatch --parsable``, then ``--dependency=afterany``)
    OUT/results/<name>-<hash>/  each task's report folder (written by the task)
    OUT/gathered/               sweep.md, sweep.json, sweep.png (written by the gather job)
    OUT/logs/                   SLURM's output of each task

The scripts name the shearband of the environment that writes them and its LAMMPS by absolute
path (a job does not see the submitter's PATH, and an environment called as ``.venv/bin/...``
is never on it); ``--lmp`` (or $SHEARBAND_LMP) names another LAMMPS, a bare name being looked up
on the job's PATH after the ``--setup`` lines (``--lmp lmp --setup 'module load lammps'``).

The launcher of each task is ``mpirun -np $SLURM_NTASKS -hostfile HOSTS`` (the default; the
mpirun beside the LAMMPS, MPICH's hydra, with a host file listing one line per rank of the
allocation, from ``srun hostname``) or ``srun --mpi=pmi2 --kill-on-bad-exit=1 -n $SLURM_NTASKS``
(``--launcher srun``; ``--mpi`` names another plugin of srun, e.g. pmix; a rank that fails ends
the step instead of leaving the others waiting). MPICH keeps its start-up exchange in a shared
memory file named after the PMI job name, /dev/shm/mpich_shm_<hash>_0, left behind by a launch
that is killed. Under srun that name is SLURM's job and step id: a later job of the same id (a
SLURM whose job ids start again at 1, as a fresh one-node SLURM's do) attaches to the stale file
and fails in MPI_Init ("failed to unpack address, invalid bandwidth 0.00" from UCX, or "Message
truncated"). hydra's job name holds its mpiexec's pid, so the default launcher does not meet it
(unless a pid comes round again); the srun launcher sets MPIR_CVAR_NOLOCAL=1 (unless --setup
sets it), which keeps MPICH from making that file (the ranks of a node then talk through the
netmod, UCX's own shared memory). docs/validation.md gives the failure counts of each setting.
Either way the run checks that LAMMPS ran as one run of that many ranks
(dem.process.check_ranks). Where SLURM answers (``sinfo``),
``--ntasks`` above the CPUs of the partition is refused before anything is written.  A task that
is run again resumes: ``shearband validate`` skips what its report folder already holds, and the
DEM run resumes from its last restart file.  Its log shows the run's progress lines.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from comparison.pipeline.validate import check_scene
from dem.process import LMP_ENV, find_executable
from theory.kit.errors import ParameterError
from theory.kit.files import atomic_write, make_folder
from theory.kit.scene import Scene

LAUNCHERS = ("mpirun", "srun")
#: The launcher of the job scripts without --launcher (the module's docstring says why).
LAUNCHER = "mpirun"
#: srun's MPI plugin for the srun launcher: the pip-installed MPICH needs pmi2 (SLURM's default
#: MpiDefault=none starts N independent one-rank runs).
SRUN_MPI = "pmi2"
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


def mpirun_beside(lmp: str) -> str:
    """The mpirun of the mpirun launcher: the one beside an ``lmp`` given by path, if there, else
    ``mpirun`` on the job's PATH."""
    if os.sep in lmp:
        here = Path(lmp).parent / "mpirun"
        if here.is_file() and os.access(here, os.X_OK):
            return str(here)
    return "mpirun"


def executables(lmp: str | None = None) -> tuple[str, str, list[str]]:
    """(shearband, lmp, notes): what the job scripts run.  shearband: the one beside the Python
    that runs this (the environment's), by absolute path.  lmp: ``lmp`` (``--lmp``), else
    $SHEARBAND_LMP, else the environment's by absolute path; a path is made absolute, a bare
    name is kept (the job looks it up on its PATH, e.g. after ``module load lammps``)."""

    notes = []
    try:
        shearband = find_executable("shearband")
    except ParameterError:
        shearband = "shearband"
        notes.append(f"no shearband beside {sys.executable} or on PATH: the jobs look it up on their PATH")
    chosen = lmp if lmp is not None else (os.environ.get(LMP_ENV) or None)
    if chosen is not None:
        if not chosen.strip() or "\n" in chosen:
            raise ParameterError("--lmp", chosen, "must be a path or a name of LAMMPS")
        return shearband, (str(Path(chosen).absolute()) if os.sep in chosen else chosen), notes
    try:
        return shearband, find_executable("lmp"), notes
    except ParameterError:
        notes.append(f"no lmp beside {sys.executable} or on PATH: the jobs look it up on their PATH (or give --lmp)")
        return shearband, "lmp", notes


def partition_cpus(partition: str | None = None) -> tuple[int | None, str]:
    """The CPUs of a SLURM partition (the default one without a name) by ``sinfo``: (CPUs, the
    partition's name), or (None, why they are not known).  A partition that SLURM does not list
    is a ParameterError."""
    sinfo = shutil.which("sinfo")
    if sinfo is None:
        return None, "no sinfo on PATH"
    try:
        p = subprocess.run([sinfo, "-h", "-o", "%P %C"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"sinfo failed ({exc})"
    if p.returncode != 0:
        why = (p.stderr.strip().splitlines() or [f"exit code {p.returncode}"])[-1]
        return None, f"sinfo failed ({why})"
    cpus, default = {}, None
    for line in p.stdout.splitlines():   # "debug* 0/2/0/2": allocated/idle/other/total CPUs
        name, _, counts = line.strip().partition(" ")
        if name.endswith("*"):
            name = default = name[:-1]
        total = counts.rsplit("/", 1)[-1]
        if name and total.isdigit():
            cpus[name] = cpus.get(name, 0) + int(total)
    name = partition or default
    if name is None:
        return None, "SLURM names no default partition"
    if name not in cpus:
        raise ParameterError("--partition", name, "is not a partition of this cluster (sinfo lists "
                             + (", ".join(sorted(cpus)) or "none") + ")")
    return cpus[name], name


def check_ntasks(ntasks: int, partition: str | None = None) -> str | None:
    """Refuse ``ntasks`` ranks per task above the CPUs of the partition (a job SLURM would keep
    pending for ever); None when checked, else a note saying why it could not be."""
    cpus, what = partition_cpus(partition)
    if cpus is None:
        return f"--ntasks {ntasks} not checked against the partition: {what}"
    if ntasks > cpus:
        raise ParameterError("--ntasks", ntasks, f"must be at most {cpus}, the CPUs of the partition {what} "
                             "(SLURM would keep the job pending for ever)")
    return None


def _head(comments, sbatch, partition, account) -> list[str]:
    """The first lines of a batch script: its comments, its #SBATCH options, strict mode."""
    L = ["#!/bin/bash", *comments, *[f"#SBATCH {o}" for o in sbatch]]
    L += [f"#SBATCH --{k}={v}" for k, v in (("partition", partition), ("account", account)) if v]
    return L + ["set -euo pipefail"]


def render_array(entries, root: str, *, shearband: str, lmp: str, mpirun: str = "mpirun", ntasks: int = 4,
                 time: str = "02:00:00", partition: str | None = None, account: str | None = None,
                 launcher: str = LAUNCHER, setup=(), job_name: str = "shearband", simple_shear: bool = False,
                 mpi: str = SRUN_MPI) -> str:
    """The job-array script.  ``entries``: (scene file, report folder) pairs relative to ``root``;
    ``shearband``, ``lmp`` and ``mpirun`` the executables the tasks run (:func:`executables`)."""
    if launcher not in LAUNCHERS:
        raise ParameterError("--launcher", launcher, f"must be one of {', '.join(LAUNCHERS)}")
    if isinstance(ntasks, bool) or not isinstance(ntasks, int) or ntasks < 1:
        raise ParameterError("--ntasks", ntasks, "must be a positive integer (MPI ranks per scene)")
    check_time(time)
    _check_word("--partition", partition)
    _check_word("--account", account)
    _check_word("--mpi", mpi)
    entries = list(entries)
    if not entries:
        raise ParameterError("scenes", None, "give at least one scene")
    q = shlex.quote
    L = _head(["# Written by `shearband slurm`: one array task per scene, each its own MPI run of",
               "# `shearband validate` (theory, deck, DEM run, extraction, comparison, report).",
               "# Submit with submit.sh (it also queues gather.sh to run after every task)."],
              [f"--job-name={job_name}", f"--array=0-{len(entries) - 1}", f"--ntasks={ntasks}", "--cpus-per-task=1",
               f"--time={time}", "--output=" + sbatch_word(f"{root}/logs/%x-%A_%a.out")], partition, account)
    L += ["", f"ROOT={q(root)}", f"SHEARBAND={q(shearband)}", f"LMP={q(lmp)}", "SCENES=("]
    L += [f"  {q(s)}" for s, _ in entries]
    L += [")", "REPORTS=("]
    L += [f"  {q(r)}" for _, r in entries]
    L += [")", "", 'i="${SLURM_ARRAY_TASK_ID:?run this script with sbatch (it is a job array)}"',
          'n="${SLURM_NTASKS:?no SLURM_NTASKS: run this script with sbatch}"', 'cd "$ROOT"']
    L += list(setup)
    L += ["export OMP_NUM_THREADS=1"]
    if launcher == "srun":
        L += ["# MPICH names its start-up shared memory (/dev/shm/mpich_shm_*) after srun's job and step id;",
              "# a killed launch leaves the file, and a later job of the same id fails in MPI_Init on it.",
              "# MPIR_CVAR_NOLOCAL=1 keeps MPICH from making it (the ranks talk through UCX's shared memory).",
              'export MPIR_CVAR_NOLOCAL="${MPIR_CVAR_NOLOCAL:-1}"',
              f'LAUNCHER="srun --mpi={mpi} --kill-on-bad-exit=1 -n $n"']   # a rank that fails ends the run
    else:
        L += ['HOSTS="$ROOT/logs/hosts.${SLURM_ARRAY_JOB_ID:-0}_$i"',
              'srun -n "$n" hostname | sort > "$HOSTS"   # one line per rank of this allocation',
              f'LAUNCHER="{q(mpirun)} -np $n -hostfile $HOSTS"']
    L += ['echo "task $i: ${SCENES[$i]} -> ${REPORTS[$i]} with $LAUNCHER $LMP"']
    if simple_shear:  # SS scenes: the DEM run is the result (the calibration reads the run folders)
        L += ['exec "$SHEARBAND" dem run "${SCENES[$i]}" --out "${REPORTS[$i]}" --exact-out --np "$n" '
              '--launcher "$LAUNCHER" --lmp "$LMP"']
    else:
        L += ['exec "$SHEARBAND" validate "${SCENES[$i]}" --out "${REPORTS[$i]}" --np "$n" --launcher "$LAUNCHER" '
              '--lmp "$LMP"']
    return "\n".join(L) + "\n"


def render_gather(reports, root: str, *, shearband: str, time: str = "00:30:00", partition: str | None = None,
                  account: str | None = None, setup=(), job_name: str = "shearband-gather") -> str:
    q = shlex.quote
    L = _head(["# Written by `shearband slurm`: gathers the array's report folders into one table and figure."],
              [f"--job-name={job_name}", "--ntasks=1", f"--time={time}",
               "--output=" + sbatch_word(f"{root}/logs/%x-%j.out")],
              partition, account)
    L += [f"cd {q(root)}"] + list(setup)
    L += [f"{q(shearband)} gather --allow-missing --out gathered \\"]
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


def write_slurm(scene_paths, out, *, partition=None, ntasks: int = 4, time: str = "02:00:00", launcher=LAUNCHER,
                setup=(), account=None, lmp: str | None = None, mpi: str = SRUN_MPI, say=None) -> list[Path]:
    """Write scenes/, array.sh, gather.sh and submit.sh into ``out``; return their paths.
    ``lmp``: the LAMMPS of the jobs (:func:`executables`); ``mpi``: srun's MPI plugin.  ``say``
    takes the notes (what the jobs run, a check that could not be made; default stderr)."""



    if say is None:
        def say(line):
            print(line, file=sys.stderr, flush=True)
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
    shearband, lmp, notes = executables(lmp)
    entries, tomls = [], {}
    for k, s in enumerate(scenes):
        label = _NAME.sub("_", s.name or s.case)
        sf = Path("scenes") / f"{k:02d}-{label}.toml"
        tomls[sf] = s.to_toml()
        entries.append((str(sf), str(Path("results") / f"{label}-{s.short_hash}")))
    root = str(out)
    # the scripts are rendered (and their options checked) before anything is written
    scripts = {"array.sh": render_array(entries, root, shearband=shearband, lmp=lmp, mpirun=mpirun_beside(lmp),
                                        ntasks=ntasks, time=time, partition=partition, account=account,
                                        launcher=launcher, setup=setup, simple_shear=simple_shear, mpi=mpi),
               "gather.sh": render_gather([r for _, r in entries], root, shearband=shearband, partition=partition,
                                          account=account, setup=setup),
               "submit.sh": render_submit(root)}
    note = check_ntasks(ntasks, partition)  # every option checked (the scripts rendered) before this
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
    for line in notes + ([note] if note else []) + [f"the jobs run {shearband} with {lmp}"]:
        say(line)
    return files
