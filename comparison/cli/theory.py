"""The theory's subcommands of ``shearband``: solve, sweep, simple-shear, transition, paper
(registered by :func:`comparison.cli.main.main`)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from comparison.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    MATERIAL_FLAGS,
    add_model_argument,
    add_output,
    add_scene_arguments,
    int_in,
    model_spec,
    scene_from_args,
)
from theory.figures import write_paper
from theory.kit.errors import ParameterError, SolverError
from theory.kit.numfmt import finite, format_pm, num
from theory.kit.scene import Scene
from theory.model import Model
from theory.modelfile import solve_kwargs
from theory.simple_shear import at_inertial
from theory.solver import continuation, solve_scene, sweep
from theory.transition import transition
from theory.uncertainty import solution_se

#: Most values of one sweep (``sweep --n``): each solution keeps its profiles (up to 20 KB on
#: NODES_MAX nodes) and takes milliseconds to seconds, so 1e5 of them stay within 2 GB and hours.
MAX_SWEEP_POINTS = 100_000
#: Most points per curve of ``paper``: it solves seven curves at every point and checks the
#: claims on them (ten thousand points: 7e4 solutions, within MAX_SWEEP_POINTS).
MAX_PAPER_POINTS = 10_000


# ---------------------------------------------------------------------- theory subcommands
def cmd_solve(args) -> int:
    spec = model_spec(args, args.scene)
    scene = scene_from_args(args)
    walls = {}
    for key in ("wall_slip", "wall_flux"):
        value = getattr(args, key, None)
        if value is not None:
            if len(value) > 2:
                raise ParameterError("--" + key.replace("_", "-"), value, "takes one number (both walls) or two "
                                     "(bottom, top)")
            walls[key] = value[0] if len(value) == 1 else value

    sol = solve_scene(scene, spec, tol=args.tol, **walls)
    summary = sol.summary()
    if spec is not None and sol.converged and not walls:
        errors = solution_se(spec, scene)   # propagated from the model file's covariance
        summary |= {f"{k}_se": v for k, v in errors.items() if k != "parameters"}
        summary["walls"] = spec.walls_note(scene)
    if args.json:  # the object with its status, converged or not
        print(json.dumps(summary, allow_nan=False, default=_json_default))
    elif sol.converged:
        print(sol.report())
        if "stress_ratio_se" in summary:
            print(f"s/p = {format_pm(sol.stress_ratio, summary['stress_ratio_se'])}, delta/d = "
                  f"{format_pm(sol.thickness, summary['thickness_se'])} (standard errors propagated from the "
                  "model file's covariance)")
        if spec is not None:
            print(f"walls: {summary.get('walls', spec.walls_note(scene))}")
    if not sol.converged:  # one line on stderr, exit code 1
        raise SolverError(sol.status, f"case {scene.case} at U = {scene.U:g}: {sol.message}")
    return EXIT_OK


def _json_default(obj):
    try:
        return float(obj)
    except (TypeError, ValueError):
        return str(obj)


def cmd_paper(args) -> int:
    out = Path(args.out)
    write_paper(out, n_points=args.points)
    return EXIT_OK


SWEEP_PARAMS = ("U", "H", "psi", "e", "epsilon", "nu_s")


def cmd_sweep(args) -> int:
    import numpy as np


    if args.along not in SWEEP_PARAMS:
        raise ParameterError("--along", args.along, f"must be one of {', '.join(SWEEP_PARAMS)}")
    if args.U is None and not args.scene and args.along == "U":
        args.U = args.min  # the sweep sets U; the scene needs a value to validate
    spec = model_spec(args, args.scene)
    if spec is not None and args.along in MATERIAL_FLAGS:
        raise ParameterError("--along", args.along, "cannot vary a material parameter with --model (the file fixes it)")
    scene = scene_from_args(args)
    if not (math.isfinite(args.min) and math.isfinite(args.max) and args.min < args.max) or (
            args.log and args.min <= 0):
        raise ParameterError("--min/--max", (args.min, args.max), "need finite min < max (and min > 0 with --log)")
    values = np.geomspace(args.min, args.max, args.n) if args.log else np.linspace(args.min, args.max, args.n)
    params = solve_kwargs(spec, scene)

    if args.along == "U":
        sols = sweep(scene.case, values, **params)
    else:
        params.pop(args.along, None)
        sols = continuation(scene.case, args.along, list(values), U=scene.U, **params)
    rows = [s.summary() for s in sols]
    for r, v in zip(rows, values):
        r[args.along] = float(v)
    if args.json:
        print(json.dumps(rows, default=_json_default))
    else:
        print(f"{args.along:>10} {'s/p':>12} {'delta/d':>12} {'U/delta':>10}  status")
        for r in rows:
            print(f"{r[args.along]:10.4g} {num(r['stress_ratio'], '.6g', 12)} {num(r['thickness'], '.6g', 12)} "
                  f"{num(r['inertial_parameter'], '.6g', 10)}  {r['status']}"
                  f"{'' if r['regime'] == 'continuum' else ', ' + r['regime']}")
    return EXIT_OK if all(s.converged or s.status == "no_solution" for s in sols) else EXIT_FAILED


def cmd_simple_shear(args) -> int:
    import numpy as np


    if args.nu and args.I:
        raise ParameterError("--I", args.I, "give either --nu or --I, not both")
    if args.I and not all(math.isfinite(i) and i > 0 for i in args.I):
        raise ParameterError("--I", args.I, "must be finite numbers > 0")
    spec = model_spec(args)
    scene = Scene.from_params("EE", 1.0, e=args.e, epsilon=args.epsilon, nu_s=args.nu_s, mu=args.mu)
    if spec is not None:
        spec.check_material(scene.e, scene.epsilon, where="simple-shear")
        m = spec.model()
    else:
        m = Model(scene.e, scene.epsilon, scene.nu_s)
    if args.I:
        st = at_inertial(args.I, m)
        rows = [{"I": float(i), "nu": float(n), "stress_ratio": float(r), "temperature": float(t),
                 "inertial_parameter": float(i)}
                for i, n, r, t in zip(st["I"], st["nu"], st["stress_ratio"], st["temperature"])]
    else:
        nu = np.asarray(args.nu if args.nu else np.linspace(0.45, m.nu_s, 12), dtype=float)
        if not np.all(np.isfinite(nu) & (nu > 0) & (nu <= m.nu_s)):
            raise ParameterError("--nu", args.nu, f"must lie in (0, nu_s = {m.nu_s:g}]")
        ratio, inertial = m.simple_shear(nu)
        with np.errstate(divide="ignore"):
            T = np.where(nu < m.nu_s, 1.0 / m.f1(np.minimum(nu, m.nu_s * (1 - 1e-15))), 0.0)
        rows = [{"nu": float(a), "stress_ratio": finite(b), "inertial_parameter": float(c), "I": float(c),
                 "temperature": float(t)} for a, b, c, t in zip(nu, ratio, inertial, T)]  # s/p inf at nu_s: None
    y = m.yield_stress_ratio()
    out = {"yield_stress_ratio": y if math.isfinite(y) else None, "nu_s": m.nu_s, "e": m.e, "epsilon": m.epsilon,
           "model": spec.summary() if spec else None, "rows": rows}
    if args.json:
        print(json.dumps(out))
    else:
        if spec is not None:
            print(f"model file {spec.path}")
        if math.isfinite(y):
            print(f"yield stress ratio (simple shear at nu_s = {m.nu_s:g}): {y:.6f}")
        else:
            print(f"yield stress ratio: none (the f2 form {m.f2_form!r} diverges at nu_s = {m.nu_s:g}, "
                  "so s/p grows without bound as I -> 0)")
        print(f"{'I':>10} {'nu':>8} {'s/p':>10} {'T/(p/rho)':>12}")
        for r in rows:
            print(f"{r['I']:10.6g} {r['nu']:8.5f} {num(r['stress_ratio'], '.6f', 10)} {r['temperature']:12.6g}")
    return EXIT_OK


def cmd_transition(args) -> int:
    import numpy as np

    if not (args.H > 0):
        raise ParameterError("--H", args.H, "must be > 0")
    scene = Scene.from_params("BB", 1.0, H=args.H, psi=args.psi, e=args.e, epsilon=args.epsilon, nu_s=args.nu_s,
                              mu=args.mu)

    t = transition(scene.H, np.geomspace(0.05, 10, 60), psi=scene.psi, e=scene.e, epsilon=scene.epsilon,
                   nu_s=scene.nu_s)
    out = {"H": t.H, "U_ri": t.U_ri, "U_split": t.U_split, "U_fill": t.U_fill, "plateau": t.plateau,
           "nu_bed": t.nu_bed, "notes": t.notes}
    U, r, regime = t.composite()
    i = int(np.nanargmin(r))
    out["minimum"] = {"U": float(U[i]), "stress_ratio": float(r[i])}
    if args.json:
        print(json.dumps(out, allow_nan=False, default=_json_default))
    else:
        print(f"BB -> BE transition at H = {t.H:g}:")
        print(f"  rate-independent plateau s/p = {t.plateau:.5f} below U_ri = {t.U_ri:.4g} (bands 1 d thick)")
        print(f"  BB centre reaches nu_bed = {t.nu_bed:.5f} at U_split = {t.U_split:.4g}")
        print(f"  the central bed vanishes at U_fill = {t.U_fill:.4g}")
        print(f"  minimum s/p {r[i]:.5f} at U = {U[i]:.4g}")
        for n in t.notes:
            print(f"  note: {n}")
    return EXIT_OK


def _material_flags(p: argparse.ArgumentParser) -> None:
    for flag, dest in (("--e", "e"), ("--epsilon", "epsilon"), ("--nu-s", "nu_s"), ("--mu", "mu")):
        p.add_argument(flag, dest=dest, type=float)


def register(sub) -> None:
    """Add the theory's subcommands to ``sub`` (the subparsers of :func:`comparison.cli.main`)."""
    p = sub.add_parser("solve", help="solve one steady boundary-value problem (EE, BE or BB)")
    add_scene_arguments(p)
    p.add_argument("--tol", type=float, default=1e-10, help="relative tolerance (default 1e-10)")
    add_model_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    for flag, metavar, what in (
            ("--wall-slip", "X", "the slip at the bumpy wall(s) in place of Eq. 11: the speed of the flow "
                                 "relative to the wall, >= 0, in (p/rho)^1/2"),
            ("--wall-flux", "Y", "the fluctuation-energy flux INTO the flow through the bumpy wall(s) in place "
                                 "of Eq. 12 (positive: the wall is a source, as Q_B), in p (p/rho)^1/2")):
        p.add_argument(flag, dest=flag[2:].replace("-", "_"), type=float, nargs="+", metavar=metavar,
                       help=f"hybrid solve (BE, BB): impose {what}; one value (both walls) or two (bottom top, BB)")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("sweep", help="continuation along U (or H, psi, e, epsilon, nu_s)")
    add_scene_arguments(p)
    p.add_argument("--along", default="U", help=f"parameter to vary: one of {', '.join(SWEEP_PARAMS)}")
    p.add_argument("--min", type=float, default=0.1, help="first value (default 0.1)")
    p.add_argument("--max", type=float, default=3.0, help="last value (default 3)")
    p.add_argument("--n", type=int_in("--n", 2, MAX_SWEEP_POINTS, "each value is a solve that keeps its "
                                                            "profiles: 1e5 of them take up to 2 GB"), default=30,
                   help=f"number of values, 2 to {MAX_SWEEP_POINTS} (default 30)")
    p.add_argument("--log", action="store_true", help="geometric spacing")
    add_model_argument(p)
    add_output(p, cmd_sweep, json_help="print a JSON list")

    p = sub.add_parser("simple-shear", help="homogeneous simple shear: nu, s/p and T against I (or against nu), "
                       "and the yield ratio")
    p.add_argument("--nu", type=float, nargs="+", help="volume fractions (default 12 values from 0.45 to nu_s)")
    p.add_argument("--I", type=float, nargs="+", help="inertial numbers u' d/(p/rho)^(1/2) > 0 (instead of --nu)")
    _material_flags(p)
    add_model_argument(p)
    add_output(p, cmd_simple_shear)

    p = sub.add_parser("transition", help="BB -> BE transition at hold-up H (Fig. 6)")
    p.add_argument("--H", type=float, default=10.0)
    p.add_argument("--psi", type=str)
    _material_flags(p)
    add_output(p, cmd_transition)

    p = sub.add_parser("paper", help="write Figs. 2-6 of the paper and the table of its claims")
    p.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    p.add_argument("--points", type=int_in("--points", 2, MAX_PAPER_POINTS, "a curve needs two; each "
                                           "point solves seven curves: 1e4 take up to 2 GB"), default=60,
                   help=f"points per curve, 2 to {MAX_PAPER_POINTS} (default 60)")
    p.set_defaults(func=cmd_paper)


if __name__ == "__main__":
    raise SystemExit("comparison.cli.theory only registers the theory's subcommands: run `shearband` or "
                     "`python -m comparison.cli.main` (comparison/cli/main.py:main)")
