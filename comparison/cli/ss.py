"""``shearband calibrate``: g0, f2 and f0 fitted on homogeneous-shear (SS) runs, the wall law on
BB runs of one wall build (``--walls``), written to model.toml; or, weaker, g0 and f0 from the
core bins of BB runs."""

from __future__ import annotations

import math
from pathlib import Path

from comparison.bb.calibrate_bins import calibrate_runs
from comparison.bb.compare import compare_run
from comparison.bb.walllaw import calibrate_walls, write_report
from comparison.cli.common import EXIT_OK, add_output, add_run_command, show
from comparison.cli.common import positive_float as _positive
from comparison.measure.extract import extract_run
from comparison.ss.calibrate import calibrate_homogeneous
from comparison.ss.fit import run_case
from dem.runfolder import RunFolder
from theory import solve_scene
from theory.kit.errors import ParameterError
from theory.modelfile import spec_of


# ---------------------------------------------------------------------- calibrate
def cmd_calibrate(args) -> int:
    cases = {r: run_case(r) for r in dict.fromkeys(args.runs + args.holdout)}   # refuse unfinished runs first
    ss = [r for r in args.runs if cases[r] == "SS"]
    bb = [r for r in args.runs if cases[r] != "SS"]
    if any(cases[r] != "SS" for r in args.holdout):
        raise ParameterError("--holdout", [r for r in args.holdout if cases[r] != "SS"], "must be SS runs")
    out = Path(args.out) if args.out else Path("calibration")
    if args.walls and not ss:
        raise ParameterError("--walls", args.walls, "goes with SS runs (the bulk) as RUN_DIR")
    if ss:
        walls = calibrate_walls(args.walls, progress=None) if args.walls else None   # refused before any write
        result = calibrate_homogeneous(ss, holdout=args.holdout, free=args.free)
        if bb:
            result.bb_rows = _bb_before_after(bb, result.model, args.bin_width)
        files = result.write(out, walls=walls.to_mapping() if walls is not None else None)
        if walls is not None:
            files += write_report(out, walls)
        v = result.verdicts()
        text = (f"SS calibration: {result.decision()}; chi2/dof {result.fit.chi2_reduced:.3g}; "
                f"the bar (s/p and nu within 3 % or 2 s.e.) {'met' if v['met'] else 'not met'}")
        show(args, {**result.to_dict(), "files": files}, text, files)
        return EXIT_OK
    if args.holdout or args.free:
        raise ParameterError("--holdout/--free", None, "apply to SS runs; these runs are all wall-bounded (BB)")
    names = [n.strip() for n in args.f0_params.split(",") if n.strip()]
    result = calibrate_runs(args.runs, bin_width=args.bin_width, f0_params=names)
    files = result.write(out)    # no model.toml from these weaker data
    show(args, {**result.to_dict(), "data": "BB (core bins: weaker data)", "files": files},
         "BB calibration (core bins of wall-bounded runs: weaker data; SS runs measure the bulk)\n" + result.report(),
         files)
    return EXIT_OK


def _bb_before_after(runs, model, bin_width) -> list:
    """s/p and delta of BB runs with the paper's forms and with the SS-calibrated ones."""
    spec = spec_of(model)
    rows = []
    for r in runs:
        rf = RunFolder.open(r)
        spec.check_material(rf.scene.e, rf.scene.epsilon, where=rf.path.name)
        prof = extract_run(rf, bin_width=bin_width)
        c0 = compare_run(rf, prof)
        sol = solve_scene(rf.scene, spec)
        c1 = compare_run(rf, prof, solution=sol) if sol.converged else None
        for i, row in enumerate(c0.rows):
            if row["quantity"] not in ("s/p", "delta/d"):
                continue
            after = c1.rows[i] if c1 else {"theory": math.nan, "distance": math.nan}
            rows.append({"run": rf.path.name, "quantity": row["quantity"], "dem": row["dem"],
                         "theory_before": row["theory"], "theory_after": after["theory"],
                         "before": row["distance"], "after": after["distance"]})
    return rows


def register(subparsers) -> None:
    p = add_run_command(subparsers, "calibrate", "measure g0, f2, f0 in homogeneous-shear (SS) runs (or, weaker, "
                        "in the core bins of BB runs); fit the g0 and f0 forms; write model.toml")
    p.add_argument("--holdout", nargs="+", default=[], metavar="RUN_DIR",
                   help="SS runs left out of the fit; the report gives the fitted theory's prediction error on them")
    p.add_argument("--free", nargs="+", default=None, metavar="PARAM",
                   help="SS: parameters fitted besides g0.nu_s and f0.coeff (default: those the data demand, by the "
                        "rule of comparison.ss.calibrate): f0.exponent, f0.nu_c, f0.nu_0, f2.scale, f2.exponent, "
                        "f2.cutoff")
    p.add_argument("--walls", nargs="+", default=[], metavar="BB_RUN",
                   help="BB runs of one wall build: fit a wall law (slip and wall dissipation against the first "
                        "layer's T) and add it to model.toml")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), default=0.5,
                   help="BB: slab width in d (default 0.5)")
    p.add_argument("--f0-params", dest="f0_params", default="coeff",
                   help="BB: parameters of F0Paper to fit, comma-separated (default coeff; also exponent, nu_0, nu_c)")
    add_output(p, cmd_calibrate, out="output folder for model.toml, the figure and the report (default calibration/)")
