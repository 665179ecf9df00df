"""The ``shearband`` command line.

Subcommands of the theory live here; ``dem`` and ``comparison`` add theirs through a
``register(subparsers)`` function in their own ``cli`` module, imported only when present, so
that ``shearband solve`` stays quick.  Every :class:`~theory.errors.ShearbandError` becomes a
one-line message on stderr and exit code 2; a solver that does not converge exits with 1.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import math
import sys
from pathlib import Path

from .errors import ParameterError, ShearbandError
from .scene import CASES, Scene

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

#: Modules that contribute subcommands through ``register(subparsers)``.
PLUGINS = ("dem.cli", "comparison.cli", "comparison.validate_cli")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse already exits with code 2)."""

    def error(self, message):  # pragma: no cover - exercised through the CLI tests
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def add_scene_arguments(parser: argparse.ArgumentParser, scene_file: bool = True) -> None:
    """The scene flags shared by every subcommand that takes a scene.

    Either a scene file (positional ``SCENE``) or ``--case`` with the parameter flags.
    """
    if scene_file:
        parser.add_argument("scene", nargs="?", metavar="SCENE", help="scene TOML file (inputs/*.toml)")
    g = parser.add_argument_group("scene parameters (paper defaults for what is not given)")
    g.add_argument("--case", type=str.upper, help=f"one of {', '.join(CASES)}")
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
        if args.case is None and args.U is None and not any(v is not None for v in flags.values()) and not dem:
            return scene
        base = scene.to_dict()
        base.pop("dem", None)
        merged = {**base, **{k: v for k, v in flags.items() if v is not None}}
        if args.case is not None:
            merged["case"] = args.case
        if args.U is not None:
            merged["U"] = args.U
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


# ---------------------------------------------------------------------- theory subcommands
def _cmd_solve(args) -> int:
    from .solver import solve_scene

    scene = scene_from_args(args)
    sol = solve_scene(scene, tol=args.tol)
    if args.json:
        print(json.dumps(sol.summary(), allow_nan=False, default=_json_default))
    else:
        print(sol.report())
    return EXIT_OK if sol.converged else EXIT_FAILED


def _json_default(obj):
    try:
        return float(obj)
    except (TypeError, ValueError):
        return str(obj)


def _cmd_paper(args) -> int:
    from .figures import write_paper

    out = Path(args.out)
    write_paper(out, n_points=args.points)
    return EXIT_OK


def _cmd_sweep(args) -> int:
    import numpy as np

    from .solver import sweep

    if args.U is None and not args.scene:
        args.U = args.U_min  # the sweep sets U; the scene needs a value to validate
    scene = scene_from_args(args)
    if args.n < 2:
        raise ParameterError("--n", args.n, "must be >= 2")
    if not (0 < args.U_min < args.U_max):
        raise ParameterError("--U-min/--U-max", (args.U_min, args.U_max), "need 0 < U_min < U_max")
    U = np.geomspace(args.U_min, args.U_max, args.n) if args.log else np.linspace(args.U_min, args.U_max, args.n)
    sols = sweep(scene.case, U, **scene.theory_params())
    rows = [s.summary() for s in sols]
    if args.json:
        print(json.dumps(rows, default=_json_default))
    else:
        print(f"{'U':>10} {'s/p':>12} {'delta/d':>12} {'I':>10}  status")
        for r in rows:
            print(f"{r['U']:10.4g} {_fmt(r['stress_ratio'])} {_fmt(r['thickness'])} {_fmt(r['inertial_parameter'], 10)}  {r['status']}")
    return EXIT_OK if all(s.converged for s in sols) else EXIT_FAILED


def _fmt(x, width=12):
    return f"{x:{width}.6g}" if x is not None and math.isfinite(x) else f"{'-':>{width}}"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="shearband", description="Kinetic theory of dense granular shear bands beside LAMMPS DEM")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("solve", help="solve one steady boundary-value problem (EE, BE or BB)")
    add_scene_arguments(p)
    p.add_argument("--tol", type=float, default=1e-10, help="relative tolerance (default 1e-10)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_solve)

    p = sub.add_parser("sweep", help="continuation along U")
    add_scene_arguments(p)
    p.add_argument("--U-min", dest="U_min", type=float, default=0.1)
    p.add_argument("--U-max", dest="U_max", type=float, default=3.0)
    p.add_argument("--n", type=int, default=30)
    p.add_argument("--log", action="store_true", help="geometric spacing in U")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("paper", help="write Figs. 2-6 of the paper and the table of its claims")
    p.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    p.add_argument("--points", type=int, default=60, help="points per curve")
    p.set_defaults(func=_cmd_paper)

    for name in PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name not in (name, name.split(".")[0]):
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * args.verbose, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except ShearbandError as exc:
        print(f"shearband {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"shearband {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head and the like
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
