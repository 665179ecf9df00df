"""``shearband validate``, ``sweep-dem``, ``slurm`` and ``gather`` (registered by comparison.cli.main).

Heavy imports happen inside the commands.  Bad input raises a ParameterError (exit code 2); a
failure of the work another ShearbandError (exit code 1), as ``validate`` when the theory does
not converge.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from comparison.cli.common import (
    DEM_OVERRIDES,
    EXIT_FAILED,
    EXIT_OK,
    add_dem_flags,
    add_model_argument,
    add_output,
    add_reader_argument,
    dem_flags,
    show,
)
from comparison.cli.dem import LMP_HELP, VALIDATE_NP, add_launch_arguments, check_np
from comparison.pipeline.cluster import LAUNCHER, LAUNCHERS, SRUN_MPI, write_slurm
from comparison.pipeline.gather import gather
from comparison.pipeline.sweeps import run_sweep
from comparison.pipeline.validate import check_scene, validate
from theory.kit.errors import ParameterError
from theory.kit.numfmt import format_pm, to_json
from theory.kit.scene import Scene
from theory.modelfile import load


def load_scene(path, overrides: dict | None = None):
    """A scene file, with DEM settings overridden (the scene checked again as a whole, as the
    file's own)."""

    scene = Scene.load(path)
    if overrides:
        if scene.dem is None:
            raise ParameterError("scene", str(path), "has no [dem] table to override")
        if scene.case == "SS" and "wall_area" in overrides:
            raise ParameterError("--wall-area", overrides["wall_area"], "not used by case SS (no walls)")
        data = scene.to_dict()
        data["dem"] = {**data["dem"], **{k: float(v) for k, v in overrides.items()}}
        scene = Scene.from_mapping(data, where=Path(path).name)
    return scene


def register(subparsers) -> None:
    p = subparsers.add_parser("validate", help="theory, DEM deck, run, extraction, comparison and report for one scene")
    p.add_argument("scene", metavar="SCENE", help="scene TOML with a [dem] table (e.g. inputs/validate-bb-small.toml)")
    p.add_argument("--out", help="report folder (default out/validate/<scene name>-<short hash>)")
    add_launch_arguments(p, np=VALIDATE_NP)
    add_reader_argument(p)
    add_model_argument(p, "the theory uses its forms; the report goes to OUT/model-<hash>/ and the DEM run of "
                       "OUT/run is reused")
    p.add_argument("--force", action="store_true", help="redo every stage except a complete DEM run")
    p.add_argument("--strict", action="store_true", help="exit with 1 when a verdict fails")
    add_dem_flags(p, "DEM settings that override the scene's [dem] table (they change its hash)", DEM_OVERRIDES)
    add_output(p, cmd_validate, json_help="print one JSON object (stage records, verdicts)")

    p = subparsers.add_parser("sweep-dem", help="validate a set of scenes, several at a time, and gather them")
    p.add_argument("scenes", nargs="+", metavar="SCENE")
    p.add_argument("--jobs", type=int, help="scenes run at once (default: cores // np)")
    add_launch_arguments(p, launcher=False)
    p.add_argument("--root", default="out/validate", help="parent of the report folders (default out/validate)")
    add_dem_flags(p, "DEM settings that override the scene's [dem] table (they change its hash)", DEM_OVERRIDES)
    add_output(p, cmd_sweep_dem, out="folder of the gathered table and figure (default out/sweep)", default="out/sweep")

    p = subparsers.add_parser("slurm", help="write a SLURM job-array script (one task per scene) and its gather step")
    p.add_argument("scenes", nargs="+", metavar="SCENE")
    p.add_argument("--out", required=True, help="folder for the scripts, the scenes and the results")
    p.add_argument("--partition", help="SLURM partition")
    p.add_argument("--ntasks", type=int, default=4,
                   help="MPI ranks per scene (default 4); refused above the CPUs of the partition where sinfo answers")
    p.add_argument("--time", default="02:00:00", help="time limit per task, [D-]HH:MM:SS (default 02:00:00)")
    p.add_argument("--launcher", default=LAUNCHER, choices=LAUNCHERS,
                   help="mpirun (default: the one beside the LAMMPS, with a host file made from the allocation) "
                   "or srun --mpi=MPI (with MPIR_CVAR_NOLOCAL=1: MPICH's start-up shared memory, named after "
                   "the job and step id, fails a later job of the same id where a killed launch left it)")
    p.add_argument("--mpi", default=SRUN_MPI, help=f"srun's MPI plugin with --launcher srun (default {SRUN_MPI}, "
                   "for the pip-installed MPICH; 'srun --mpi=list' names a cluster's)")
    p.add_argument("--lmp", metavar="PATH", help=LMP_HELP + "; the scripts name it by absolute path, a bare name "
                   "is looked up on the job's PATH after the --setup lines")
    p.add_argument("--setup", action="append", default=[],
                   help="a shell line run before shearband, e.g. 'module load lammps' (repeatable); the "
                   "scripts run the shearband of this environment by absolute path")
    p.add_argument("--account", help="SLURM account")
    p.set_defaults(func=cmd_slurm)

    p = subparsers.add_parser("gather", help="gather validate report folders (or DEM run folders) into one table and figure")
    p.add_argument("dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--out", required=True, help="folder of sweep.md, sweep.json, sweep.png")
    p.add_argument("--allow-missing", dest="allow_missing", action="store_true",
                   help="list unfinished folders in the table instead of stopping (as after a cluster sweep)")
    add_output(p, cmd_gather)


def cmd_validate(args) -> int:
    check_np(args.np)
    scene = load_scene(args.scene, dem_flags(args, DEM_OVERRIDES))
    model = None
    if args.model:
        model = load(args.model)
        model.check_material(scene.e, scene.epsilon, where=scene.name or args.scene)
    res = validate(scene, args.out, np=args.np, launcher=args.launcher, progress=not args.no_progress,
                   reader=args.reader, force=args.force, model=model, lmp=args.lmp)
    if args.json:
        print(to_json({"out": str(res.out), "report": str(res.report), "results": str(res.results),
                       "stages": [vars(s) for s in res.stages], "ran": res.ran, "skipped": res.skipped,
                       "ok": res.ok, "summary": res.row()}))
    else:
        row = res.row()
        print(f"{scene.name}: s/p DEM {format_pm(row['dem_stress_ratio'], row['dem_stress_ratio_se'])}, theory "
              f"{row['theory_stress_ratio']:.4f}; delta/d DEM {row['dem_thickness']:.3f}, theory "
              f"{row['theory_thickness']:.3f}; verdicts: "
              + ", ".join(f"{k} {v}" for k, v in row["verdicts"].items()))
        print(f"report: {res.report}")
    return EXIT_FAILED if (args.strict and not res.ok) else EXIT_OK


def cmd_sweep_dem(args) -> int:
    check_np(args.np)

    scenes = [load_scene(p, dem_flags(args, DEM_OVERRIDES)) for p in args.scenes]   # all checked before any work
    for s, p in zip(scenes, args.scenes):
        if s.case != "SS":
            check_scene(s, Path(p).name)   # ... as validate checks each, naming the file
    res = run_sweep(scenes, root=args.root, out=args.out, jobs=args.jobs, np=args.np)
    show(args, res, res["markdown"], res["files"])
    return EXIT_OK if not res["failed"] else EXIT_FAILED


def cmd_slurm(args) -> int:
    check_np(args.ntasks, "--ntasks")
    files = write_slurm(args.scenes, args.out, partition=args.partition, ntasks=args.ntasks, time=args.time,
                        launcher=args.launcher, setup=args.setup, account=args.account, lmp=args.lmp, mpi=args.mpi)
    for f in files:
        print(f)
    print(f"submit with: bash {shlex.quote(str(Path(args.out) / 'submit.sh'))}", file=sys.stderr)
    return EXIT_OK


def cmd_gather(args) -> int:
    res = gather(args.dirs, args.out, allow_missing=args.allow_missing)
    show(args, res, res["markdown"], res["files"])
    return EXIT_OK
