"""``shearband dem deck``, ``shearband dem run`` and ``shearband dem summarise``.

``dem deck`` prints the deck's path; ``dem run`` prints its numbers and then, on the last line,
the run folder (``run_folder`` in its ``--json`` object), which the comparison's commands read;
``dem summarise`` writes finished runs' summary.json again with this harness's summary.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from comparison.cli.common import EXIT_OK, add_dem_flags, add_scene_arguments, dem_flags, scene_from_args
from dem.cases import CASES, case_of, resummarise, run
from theory.kit.errors import ParameterError
from theory.kit.numfmt import format_pm
from theory.kit.scene import Scene

_SS_DEM_FLAGS = ("n_spheres", "stiffness", "timestep", "target_se", "max_strain", "max_time", "seed")
_BB_ONLY_FLAGS = ("wall_area", "wall_layout")


def _ss_scene(args):
    """An SS scene from a scene file and/or the flags (flags override the file)."""

    base: dict = {}
    if getattr(args, "scene", None):
        base = Scene.load(args.scene).to_dict()
    base["case"] = "SS"
    for key in ("e", "epsilon", "nu_s", "mu", "psi", "H", "U"):
        value = getattr(args, key, None)
        if value is not None:
            base[key] = value
    if args.I is not None:
        base["I"] = args.I
    dem = dict(base.get("dem", {}))
    for key in _BB_ONLY_FLAGS:
        if getattr(args, key, None) is not None:
            raise ParameterError("--" + key.replace("_", "-"), getattr(args, key), "not used by case SS (no walls)")
    if getattr(args, "no_stresses", False):
        raise ParameterError("--no-stresses", True, "not used by case SS (its dumps always carry the contacts)")
    for key in _SS_DEM_FLAGS:
        value = getattr(args, key, None)
        if value is not None:
            dem[key] = value
    base["dem"] = dem
    return Scene.from_mapping(base, where=getattr(args, "scene", None) or "")


def _is_ss(args) -> bool:
    if args.case is not None:
        return args.case == "SS"
    if getattr(args, "scene", None):
        return Scene.load(args.scene).case == "SS"
    return False


def _scene(args):
    if _is_ss(args):
        return _ss_scene(args)
    for flag in ("I", "n_spheres", "max_strain"):
        if getattr(args, flag, None) is not None:
            raise ParameterError("--" + flag.replace("_", "-"), getattr(args, flag), "used by case SS only")
    dem = dem_flags(args)
    scene = scene_from_args(args, dem=dem or None)
    if scene.dem is None:   # a theory-only scene: the default [dem] table, checked with the scene

        path = getattr(args, "scene", None)
        scene = Scene.from_mapping({**scene.to_dict(), "dem": {}}, where=Path(path).name if path else "")
    return scene


def _add_dem_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p, cases=tuple(CASES))
    g = add_dem_flags(p, "DEM settings (the [dem] table of a scene file)")
    g.add_argument("--no-stresses", dest="no_stresses", action="store_true", help="do not dump contacts")
    s = p.add_argument_group("case SS (homogeneous simple shear in a periodic box)")
    s.add_argument("--I", type=float, help="inertial number gamma_dot d (rho/p)^(1/2), in (0, 1]")
    s.add_argument("--n-spheres", dest="n_spheres", type=int, help="spheres in the box (default 1000)")
    s.add_argument("--max-strain", dest="max_strain", type=float, help="limit on production strain (default 20)")
    p.add_argument("--out", default="runs", help="parent folder of the run folder (default runs/)")
    p.add_argument("--exact-out", dest="exact_out", action="store_true", help="use --out itself as the run folder")


#: MPI ranks of a DEM run of `dem run` and `sweep-dem` (a sweep runs cores // np scenes at once).
DEFAULT_NP = 1
#: MPI ranks of the main job, `validate`: 2 where the machine has 2 cores or more, on which the
#: default scene reaches its verdict in 0.81 of the wall time of one rank (python
#: benchmarks/bench_dem.py --only verdict; docs/results/bench-dem.md).
VALIDATE_NP = 2 if (os.cpu_count() or 1) >= 2 else 1


def launcher_line(text: str) -> str:
    """An argparse type: a launcher command line that a shell can split into words (balanced
    quotes, at least one word); the text itself is kept (dem.process splits it)."""
    import shlex

    try:
        words = shlex.split(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--launcher must be a command line a shell can split, e.g. 'srun -n 4' "
                                         f"({exc}) (got {text!r})") from None
    if not words:
        raise argparse.ArgumentTypeError(f"--launcher must name a command, e.g. 'srun -n 4' (got {text!r})")
    return text


#: What --lmp chooses, and in which order (dem.process.find_lmp).
LMP_HELP = ("the LAMMPS executable: a path, or a name looked up on PATH (e.g. 'lmp' after 'module load lammps'); "
            "without it $SHEARBAND_LMP, else the lmp beside the Python that runs shearband, else lmp on PATH")


def add_launch_arguments(p: argparse.ArgumentParser, launcher: bool = True, np: int = DEFAULT_NP) -> None:
    """``--np`` (and ``--launcher``, ``--lmp``, ``--no-progress``), with the command's default ranks."""
    p.add_argument("--np", type=int, default=np, help=f"MPI ranks (default {np})")
    if launcher:
        p.add_argument("--launcher", type=launcher_line, help="MPI launcher instead of 'mpirun -np N', e.g. "
                       "'srun --mpi=pmi2 -n 4' or 'mpirun -np 8 -hostfile hosts'")
        p.add_argument("--lmp", metavar="PATH", help=LMP_HELP)
        p.add_argument("--no-progress", dest="no_progress", action="store_true",
                       help="no progress (a bar on a terminal, else a line every 30 s)")


def check_np(value: int, name: str = "--np") -> None:
    """Refuse MPI ranks below one (``--np``, or the flag ``name`` that gives them)."""
    if value < 1:
        raise ParameterError(name, value, "must be a positive integer (MPI ranks)")


def cmd_deck(args) -> int:
    scene = _scene(args)
    path = case_of(scene).write_deck(scene, args.out, exact=args.exact_out)
    print(path)
    return EXIT_OK


def cmd_run(args) -> int:
    check_np(args.np)
    scene = _scene(args)

    folder = case_of(scene).resolve_folder(scene, args.out, args.exact_out)
    summary = run(scene, args.out, np=args.np, launcher=args.launcher, progress=not args.no_progress,
                  exact=args.exact_out, echo=args.echo, lmp=args.lmp)
    if args.json:
        print(json.dumps({**summary, "run_folder": str(folder)}, default=str))
        return EXIT_OK
    if scene.case == "SS":
        _print_ss(summary)
    else:
        sp = summary["stress_ratio"]
        pr = summary["pressure_measured"]
        print(f"s/p = {format_pm(sp['mean'], sp['se'])}   p_top = {format_pm(pr['top']['mean'], pr['top']['se'])}   "
              f"p_bottom = {format_pm(pr['bottom']['mean'], pr['bottom']['se'])}   "
              f"gap = {summary['gap']['mean']:.4f} d   t_production = {summary['t_production']:.1f}   "
              f"stop: {summary['stop_reason']}   wall time {summary['wall_time_s']:.1f} s")
        if not summary["regime"]["in_theory_regime"]:
            print("warning: outside the regime of the theory: " + json.dumps(summary["regime"]))
    print(folder)  # the run folder, on a line of its own: what the next command reads
    return EXIT_OK


def cmd_summarise(args) -> int:
    for folder in args.runs:
        summary = resummarise(folder)
        sp = summary["stress_ratio"]
        print(f"{folder}: summary.json written again (s/p = {format_pm(sp['mean'], sp['se'])}, "
              f"overlap_ok = {summary['regime']['overlap_ok']})")
    return EXIT_OK


def _print_ss(summary: dict) -> None:
    def f(key):
        return format_pm(summary[key]["mean"], summary[key]["se"])

    print(f"s/p = {f('stress_ratio')}   nu = {f('volume_fraction')}   I = {f('inertial_number')}   "
          f"T = {f('temperature')}   P_yy = {f('pressure_measured')}   "
          f"strain_production = {summary['strain_production']:.2f}   stop: {summary['stop_reason']}   "
          f"wall time {summary['wall_time_s']:.1f} s")
    if not summary["regime"]["homogeneous_simple_shear"]:
        r = summary["regime"]
        print("warning: not homogeneous simple shear: " + json.dumps(
            {k: r[k] for k in ("overlap_ok", "crystallised", "banded", "steady_detected")}))


def register(subparsers) -> None:
    p = subparsers.add_parser("dem", help="LAMMPS plane-shear runs (write decks, run them)")
    sub = p.add_subparsers(dest="dem_command", metavar="ACTION", parser_class=type(p))
    sub.required = True
    d = sub.add_parser("deck", help="write the LAMMPS deck of a scene (no run)")
    _add_dem_arguments(d)
    d.set_defaults(func=cmd_deck)
    r = sub.add_parser("run", help="run (or resume) a scene's DEM with a progress bar")
    _add_dem_arguments(r)
    add_launch_arguments(r)
    r.add_argument("--echo", action="store_true", help="echo LAMMPS's screen output")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    r.set_defaults(func=cmd_run)
    m = sub.add_parser("summarise", help="write finished run folders' summary.json again with this harness's "
                       "summary (the runs are not touched)")
    m.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished dem run folders")
    m.set_defaults(func=cmd_summarise)
