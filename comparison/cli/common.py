"""The pieces every subcommand of ``shearband`` shares: the parser class, the exit codes, the
argument types, the scene and model flags, the output options, run folders and how a command
shows what it made."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from comparison.measure.extract import check_bb_run, check_run_bins
from dem.runfolder import RunFolder
from theory.kit.errors import FileWriteError, ParameterError
from theory.kit.files import make_folder
from theory.kit.numfmt import to_json
from theory.kit.scene import CASES, Scene
from theory.modelfile import load

#: Exit codes: success, a failure of the work (no convergence, LAMMPS, I/O), bad input.
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse already exits with code 2)."""

    def error(self, message):  # pragma: no cover - exercised through the CLI tests
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _checked(name, cast, ok, what):
    """An argparse type: ``cast(text)`` that ``ok`` accepts, else an error naming the flag."""
    def conv(text):
        try:
            v = cast(text)
        except ValueError:
            v = None
        if v is None or not ok(v):
            raise argparse.ArgumentTypeError(f"{name} must be {what} (got {text!r})")
        return v
    return conv


def positive_float(name):
    """An argparse type: a finite number > 0."""
    return _checked(name, float, lambda v: math.isfinite(v) and v > 0, "a finite number > 0")


def positive_int(name):
    """An argparse type: an integer >= 1."""
    return _checked(name, int, lambda v: v >= 1, "an integer >= 1")


def int_in(name, lo: int, hi: int, why: str):
    """An argparse type: an integer in [lo, hi]; ``why`` gives the reason of the bounds."""
    return _checked(name, int, lambda v: lo <= v <= hi, f"an integer in [{lo}, {hi}] ({why})")


def add_output(p: argparse.ArgumentParser, func, *, json_help: str = "print one JSON object", out=None,
               **out_kw) -> None:
    """A subcommand's ``--out`` (when ``out`` is its help), ``--json`` and function."""
    if out is not None:
        p.add_argument("--out", help=out, **out_kw)
    p.add_argument("--json", action="store_true", help=json_help)
    p.set_defaults(func=func)


def add_scene_arguments(parser: argparse.ArgumentParser, scene_file: bool = True,
                        cases: tuple[str, ...] = CASES) -> None:
    """The scene flags shared by every subcommand that takes a scene.

    Either a scene file (positional ``SCENE``) or ``--case`` (one of ``cases``) with the
    parameter flags.
    """
    if scene_file:
        parser.add_argument("scene", nargs="?", metavar="SCENE", help="scene TOML file (inputs/*.toml)")
    g = parser.add_argument_group("scene parameters (paper defaults for what is not given)")
    g.add_argument("--case", type=str.upper, help=f"one of {', '.join(cases)}")
    g.add_argument("--U", type=float, help="top-wall velocity in (p/rho)^(1/2)")
    g.add_argument("--psi", type=str, help="bumpiness in radians, or e.g. pi/4 (BE, BB)")
    g.add_argument("--H", type=float, help="hold-up: flowing spheres per unit wall area d^2 (BB)")
    g.add_argument("--e", type=float, help="normal coefficient of restitution (0, 1]")
    g.add_argument("--epsilon", type=float, help="effective coefficient of restitution (0, 1]")
    g.add_argument("--nu-s", dest="nu_s", type=float, help="volume fraction at which g0 diverges (0.4, 0.64)")
    g.add_argument("--mu", type=float, help="contact friction (sets epsilon and nu_s from the literature table)")


def scene_from_args(args: argparse.Namespace, dem: dict | None = None) -> Scene:
    """The scene named by a file, or built from the flags; flags override a file's values."""
    flags = {k: getattr(args, k, None) for k in ("psi", "H", "e", "epsilon", "nu_s", "mu")}
    path = getattr(args, "scene", None)
    if path:
        scene = Scene.load(path)
        given = {k: v for k, v in {**flags, "case": args.case, "U": args.U}.items() if v is not None}
        if not given and not dem:
            return scene
        base = scene.to_dict()
        base.pop("dem", None)
        merged = {**base, **given}
        dem_table = dict(scene.to_dict().get("dem", {}))
        dem_table.update(dem or {})
        if dem_table:
            merged["dem"] = dem_table
        # a flag that moves the case away from BE/BB drops what the new case does not use
        if merged["case"] == "EE":
            for key in ("psi", "H"):
                if flags.get(key) is None:
                    merged.pop(key, None)
        if merged["case"] == "BE" and flags.get("H") is None:
            merged.pop("H", None)
        return Scene.from_mapping(merged, where=Path(path).name)
    if args.case is None:
        raise ParameterError("case", None, f"give a SCENE file or --case (one of {', '.join(CASES)})")
    if args.U is None:
        raise ParameterError("U", None, "must be given (top-wall velocity in (p/rho)^(1/2), >= 0)")
    return Scene.from_params(args.case, args.U, dem=dem, **flags)


MATERIAL_FLAGS = ("e", "epsilon", "nu_s", "mu")


def add_model_argument(parser: argparse.ArgumentParser, more: str = "") -> None:
    """``--model FILE``: the theory with a model file's fitted forms (every command that solves)."""
    parser.add_argument("--model", metavar="FILE",
                        help="model file of fitted g0/f0 forms (model.toml written by shearband calibrate)"
                        + (f": {more}" if more else ""))


def model_spec(args, scene_file: str | None = None):
    """The model file named by ``--model`` (None without one).  Without a scene file and without
    material flags its material becomes the scene's; otherwise the two must agree."""
    if not getattr(args, "model", None):
        return None

    spec = load(args.model)
    flags = {k: getattr(args, k, None) for k in MATERIAL_FLAGS}
    if not scene_file and all(v is None for v in flags.values()):
        args.e, args.epsilon, args.nu_s = spec.e, spec.epsilon, spec.nu_s
    elif flags.get("nu_s") is not None:
        raise ParameterError("--nu-s", flags["nu_s"], "cannot be given with --model (the model file's g0 sets nu_s)")
    return spec


#: The dump parser of every command that reads dumps (``extract``, ``validate``): the same
#: frames by either; numpy is the faster.
DEFAULT_READER = "numpy"


def show(args, data, text: str, files) -> None:
    """What a command made: ``data`` as one JSON object with ``--json``, else ``text`` and the
    files it wrote."""

    if args.json:
        print(to_json(data))
    else:
        print(text)
        print("wrote " + ", ".join(str(f) for f in files))


def add_reader_argument(p: argparse.ArgumentParser) -> None:
    """``--reader``, with the one default of every command."""
    p.add_argument("--reader", default=DEFAULT_READER, choices=("numpy", "mdanalysis"),
                   help=f"dump parser: numpy or MDAnalysis's DumpReader (same frames; numpy is faster; "
                        f"default {DEFAULT_READER})")


def add_run_command(subparsers, name: str, help: str, runs: str | None = None) -> argparse.ArgumentParser:
    """The parser of a subcommand ``name`` (``help``) that reads finished run folders: with the
    ``RUN_DIR`` positional (``args.runs``, its help ``runs``) of every such command."""
    p = subparsers.add_parser(name, help=help)
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help=runs)
    return p


def open_bb_runs(paths, command: str, bin_width=None) -> list:
    """The finished BB run folders ``paths`` of ``command``, every one checked before any work:
    finished, of case BB, and wide enough for ``bin_width`` (when given)."""


    folders = [RunFolder.open(p) for p in paths]
    for rf in folders:
        check_bb_run(rf, command)
        check_run_bins(rf, bin_width)
    return folders


# ---------------------------------------------------------------------- extract
def check_writable(path: Path) -> None:
    """Refuse, before any work, a file that cannot be written: its folder is made if needed and
    must be writable (a FileWriteError, exit code 1)."""


    folder = make_folder(Path(path).parent)
    if not os.access(folder, os.W_OK):
        raise FileWriteError(path, f"the folder {folder} is not writable")


#: The flags of the DEM settings, the [dem] table of a scene file: (flag, dest, type or choices,
#: help). ``dem run`` and ``dem deck`` take them all; validate, sweep-dem and slurm the overrides
#: (DEM_OVERRIDES) of a scene file's table.
DEM_FLAGS = (
    ("--wall-area", "wall_area", float, "area of each wall, d^2 (default 100)"),
    ("--stiffness", "stiffness", float, "normal contact stiffness k/(p d) (default 1e4)"),
    ("--timestep", "timestep", float, "time step as a fraction of the collision time: dt = t_c/X (default 50)"),
    ("--target-se", "target_se", float, "relative standard error of s/p at which production stops (default 0.01)"),
    ("--max-time", "max_time", float, "limit on production time, d (rho/p)^(1/2) (default 2000)"),
    ("--seed", "seed", int, "random seed (default: from the scene hash)"),
    ("--wall-layout", "wall_layout", ("random", "regular", "square"), "wall array"),
    ("--mu-wall", "mu_wall", float, "friction of flow-wall contacts (default: mu)"),
    ("--psi-convention", "psi_convention", str, "how the array realises psi: density (default), spacing or resting"),
    ("--wall-length", "wall_length", float, "wall length in the flow direction, d (default: a nearly square wall)"),
)
DEM_OVERRIDES = ("max_time", "target_se", "wall_area")


def add_dem_flags(p: argparse.ArgumentParser, title: str, only: tuple[str, ...] | None = None):
    """The DEM-settings flags (all, or those whose dest is in ``only``) in a group ``title``;
    returns the group."""
    g = p.add_argument_group(title)
    for flag, dest, kind, text in DEM_FLAGS:
        if only is not None and dest not in only:
            continue
        if isinstance(kind, tuple):
            g.add_argument(flag, dest=dest, choices=kind, help=text)
        else:
            g.add_argument(flag, dest=dest, type=kind, help=text)
    return g


def dem_flags(args, only: tuple[str, ...] | None = None) -> dict:
    """The DEM settings given as flags ({dest: value}); ``--no-stresses`` as ``stresses = false``."""
    out = {dest: getattr(args, dest) for _, dest, _, _ in DEM_FLAGS
           if (only is None or dest in only) and getattr(args, dest, None) is not None}
    if only is None and getattr(args, "no_stresses", False):
        out["stresses"] = False
    return out
