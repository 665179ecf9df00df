"""``shearband dem deck`` and ``shearband dem run``."""

from __future__ import annotations

import argparse
import json

from theory.cli import EXIT_OK, add_scene_arguments, scene_from_args
from theory.errors import ParameterError


def _dem_flags(args) -> dict:
    dem = {}
    for flag, key in (("wall_area", "wall_area"), ("stiffness", "stiffness"), ("target_se", "target_se"),
                      ("max_time", "max_time"), ("seed", "seed"), ("timestep", "timestep"),
                      ("wall_layout", "wall_layout"), ("mu_wall", "mu_wall"),
                      ("psi_convention", "psi_convention"), ("wall_length", "wall_length")):
        value = getattr(args, flag, None)
        if value is not None:
            dem[key] = value
    if getattr(args, "no_stresses", False):
        dem["stresses"] = False
    return dem


def _scene(args):
    dem = _dem_flags(args)
    scene = scene_from_args(args, dem=dem or None)
    if scene.dem is None:
        import dataclasses

        from theory.scene import DemSettings

        scene = dataclasses.replace(scene, dem=DemSettings().validate())
    return scene


def _add_dem_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    g = p.add_argument_group("DEM settings (the [dem] table of a scene file)")
    g.add_argument("--wall-area", dest="wall_area", type=float, help="area of each wall, d^2 (default 100)")
    g.add_argument("--stiffness", type=float, help="normal contact stiffness k/(p d) (default 1e4)")
    g.add_argument("--timestep", type=float, help="time step as a fraction of the collision time: dt = t_c/X (default 50)")
    g.add_argument("--target-se", dest="target_se", type=float,
                   help="relative standard error of s/p at which production stops (default 0.01)")
    g.add_argument("--max-time", dest="max_time", type=float,
                   help="limit on production time, d (rho/p)^(1/2) (default 2000)")
    g.add_argument("--seed", type=int, help="random seed (default: from the scene hash)")
    g.add_argument("--wall-layout", dest="wall_layout", choices=("random", "regular", "square"), help="wall array")
    g.add_argument("--mu-wall", dest="mu_wall", type=float, help="friction of flow-wall contacts (default: mu)")
    g.add_argument("--psi-convention", dest="psi_convention",
                   help="how the array realises psi: density (default), spacing or resting")
    g.add_argument("--wall-length", dest="wall_length", type=float,
                   help="wall length in the flow direction, d (default: a nearly square wall)")
    g.add_argument("--no-stresses", dest="no_stresses", action="store_true", help="do not dump contacts")
    p.add_argument("--out", default="runs", help="parent folder of the run folder (default runs/)")
    p.add_argument("--exact-out", dest="exact_out", action="store_true", help="use --out itself as the run folder")


def _cmd_deck(args) -> int:
    from .deck import write_deck

    path = write_deck(_scene(args), args.out, exact=args.exact_out)
    print(path)
    return EXIT_OK


def _cmd_run(args) -> int:
    from .runner import run

    if args.np < 1:
        raise ParameterError("--np", args.np, "must be a positive integer (MPI ranks)")
    summary = run(_scene(args), args.out, np=args.np, launcher=args.launcher, progress=not args.no_progress,
                  exact=args.exact_out, echo=args.echo)
    if args.json:
        print(json.dumps(summary, default=str))
    else:
        sp = summary["stress_ratio"]
        pr = summary["pressure_measured"]
        print(f"s/p = {sp['mean']:.5f} ± {sp['se']:.5f}   p_top = {pr['top']['mean']:.4f} ± {pr['top']['se']:.4f}   "
              f"p_bottom = {pr['bottom']['mean']:.4f} ± {pr['bottom']['se']:.4f}   "
              f"gap = {summary['gap']['mean']:.4f} d   t_production = {summary['t_production']:.1f}   "
              f"stop: {summary['stop_reason']}   wall time {summary['wall_time_s']:.1f} s")
        if not summary["regime"]["in_theory_regime"]:
            print("warning: outside the regime of the theory: " + json.dumps(summary["regime"]))
    return EXIT_OK


def register(subparsers) -> None:
    p = subparsers.add_parser("dem", help="LAMMPS plane-shear runs (write decks, run them)")
    sub = p.add_subparsers(dest="dem_command", metavar="ACTION", parser_class=type(p))
    sub.required = True
    d = sub.add_parser("deck", help="write the LAMMPS deck of a scene (no run)")
    _add_dem_arguments(d)
    d.set_defaults(func=_cmd_deck)
    r = sub.add_parser("run", help="run (or resume) a scene's DEM with a progress bar")
    _add_dem_arguments(r)
    r.add_argument("--np", type=int, default=2, help="MPI ranks (default 2)")
    r.add_argument("--launcher", help="MPI launcher command instead of 'mpirun -np N', e.g. 'srun -n 4'")
    r.add_argument("--no-progress", dest="no_progress", action="store_true")
    r.add_argument("--echo", action="store_true", help="echo LAMMPS's screen output")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    r.set_defaults(func=_cmd_run)
