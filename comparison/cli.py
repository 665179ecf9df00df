"""``shearband extract``, ``compare`` and ``calibrate`` (registered by theory.cli).

Heavy imports (MDAnalysis, h5py, matplotlib, the solver) happen inside the commands, so that
``shearband solve`` stays quick.  Bad input raises a ShearbandError, which theory.cli turns into
a one-line message and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from theory.errors import ParameterError

EXIT_OK, EXIT_FAILED = 0, 1


def _positive(name):
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number > 0 (got {text!r})") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0 (got {text!r})")
        return v
    return conv


def _pos_int(name):
    def conv(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1 (got {text!r})") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1 (got {text!r})")
        return v
    return conv


def _types(text):
    try:
        return tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--flow-types must be integers separated by commas (got {text!r})") from None


def register(subparsers) -> None:
    p = subparsers.add_parser("extract", help="bin LAMMPS dumps (or a run folder) into profiles across the gap")
    p.add_argument("inputs", nargs="+", metavar="DUMP|RUN_DIR", help="dump files in time order, or one run folder")
    p.add_argument("--axis", default="y", choices=("x", "y", "z"), help="binning direction (default y)")
    p.add_argument("--flow", default="x", choices=("x", "y", "z"), help="flow direction (default x)")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"),
                   help="slab width in d (default a quarter diameter)")
    p.add_argument("--contacts", nargs="+", help="contact dumps (dump local), for the contact stress")
    p.add_argument("--block-frames", dest="block_frames", type=_pos_int("--block-frames"),
                   help="frames per block of the uncertainty estimate (default: 1, or more for at most 256 blocks)")
    p.add_argument("--mean-window", dest="mean_window", type=_pos_int("--mean-window"),
                   help="frames pooled for the local mean velocity that T is measured about (default 100)")
    p.add_argument("--flow-types", dest="flow_types", type=_types, default=(1,),
                   help="atom types of the flowing spheres (default 1)")
    p.add_argument("--reader", default="mdanalysis", choices=("mdanalysis", "numpy"),
                   help="dump parser: MDAnalysis's DumpReader (default) or numpy (same frames, faster)")
    p.add_argument("--dt", type=_positive("--dt"), help="LAMMPS time step (a run folder's summary gives it)")
    p.add_argument("--diameter", type=_positive("--diameter"), help="sphere diameter, for a dump without radius")
    p.add_argument("--density", type=_positive("--density"), help="particle density, for a dump without mass")
    p.add_argument("--scene", help="scene TOML of bare dumps (a run folder has its own)")
    p.add_argument("--out", help="HDF5 file to write (default RUN/profiles.h5, or profiles.h5 here)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_extract)

    p = subparsers.add_parser("compare", help="solve the theory for run folders' scenes and compare with the DEM")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), help="slab width in d (default 0.25)")
    p.add_argument("--wall-offset", dest="wall_offset", type=float, default=0.5,
                   help="theory boundary above the wall-sphere centre plane, in d (default 0.5)")
    p.add_argument("--out", help="output folder (default RUN/comparison, or comparison/ for several runs)")
    p.add_argument("--model", metavar="FILE", help="model file of fitted g0/f0 forms (model.toml of shearband calibrate)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_compare)

    p = subparsers.add_parser("calibrate", help="measure g0, f2, f0 in homogeneous-shear (SS) runs (or, weaker, "
                              "in the core bins of BB runs); fit the g0 and f0 forms; write model.toml")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--holdout", nargs="+", default=[], metavar="RUN_DIR",
                   help="SS runs left out of the fit; the report gives the fitted theory's prediction error on them")
    p.add_argument("--free", nargs="+", default=[], metavar="PARAM",
                   help="SS: parameters fitted besides g0.nu_s and f0.coeff: f2_scale, f0.exponent, f0.nu_c, f0.nu_0")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), default=0.5,
                   help="BB: slab width in d (default 0.5)")
    p.add_argument("--f0-params", dest="f0_params", default="coeff",
                   help="BB: parameters of F0Paper to fit, comma-separated (default coeff; also exponent, nu_0, nu_c)")
    p.add_argument("--out", help="output folder for model.toml, the figure and the report (default calibration/)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_calibrate)

    from . import bands, decompose

    bands.register(subparsers)
    decompose.register(subparsers)


# ---------------------------------------------------------------------- extract
def cmd_extract(args) -> int:
    from .compare import to_json
    from .extract import Extraction, extract_run
    from dem.runfolder import RunFolder

    if args.flow == args.axis:
        raise ParameterError("--flow", args.flow, f"must differ from --axis {args.axis}")
    ins = [Path(p) for p in args.inputs]
    common = dict(bin_width=args.bin_width, axis=args.axis, flow=args.flow, block_frames=args.block_frames,
                  mean_window=args.mean_window,
                  flow_types=args.flow_types, reader=args.reader)
    checks = {}
    if len(ins) == 1 and ins[0].is_dir():
        rf = RunFolder.open(ins[0])
        if args.scene:
            raise ParameterError("--scene", args.scene, "a run folder has its own scene.toml")
        kw = dict(common)
        for k in ("dt", "diameter", "density"):
            if getattr(args, k) is not None:
                kw[k] = getattr(args, k)
        if args.contacts:
            kw["contacts"] = args.contacts
        prof = extract_run(rf, **kw)
        scene = rf.scene
        out = Path(args.out) if args.out else rf.path / "profiles.h5"
        checks = run_checks(prof, rf)
    else:
        for p in ins:
            if p.is_dir():
                raise ParameterError("inputs", str(p), "give one run folder, or dump files (not both)")
        scene = None
        if args.scene:
            from theory.scene import Scene

            scene = Scene.load(args.scene)
        prof = Extraction(ins, contacts=args.contacts, dt=args.dt, diameter=args.diameter, density=args.density,
                          meta={"scene_hash": scene.hash if scene else ""}, **common).run().results
        out = Path(args.out) if args.out else Path("profiles.h5")
    attrs = {"checks": json.dumps(checks, default=str)}
    if scene is None:
        attrs.update(scene="", scene_hash="")
    prof.to_hdf5(out, attrs, scene=scene)
    rows = prof.table()
    if args.json:
        print(to_json({"hdf5": str(out), "bin_width": prof.bin_width, "axis": args.axis, "n_frames": prof.n_frames,
                       "n_blocks": prof.n_blocks, "scene_hash": scene.hash if scene else "", "has_stress": prof.has_stress,
                       "checks": checks, "bins": rows}))
    else:
        print(f"{prof!r} -> {out}")
        names = ("nu", "u", "T", "sigma_xy", "sigma_yy")
        print(f"{'y':>8} " + " ".join(f"{n:>10} {'+-':>8}" for n in names))
        for r in rows:
            if r["nu"]:
                print(f"{r['y']:8.3f} " + " ".join(f"{_g(r[n], 10)} {_g(r[n + '_se'], 8, '.2g')}" for n in names))
        for name, c in checks.items():
            print(f"check {name}: {'ok' if c.get('ok') else ('n/a' if c.get('ok') is None else 'FAILED')} "
                  f"{json.dumps({k: v for k, v in c.items() if k != 'ok'}, default=str)}")
    return EXIT_OK


def _g(x, w=9, fmt=".4g"):
    return f"{x:{w}{fmt}}" if x is not None else f"{'-':>{w}}"


def run_checks(prof, rf) -> dict:
    """The checks of :mod:`comparison.checks` that a run folder's files allow."""
    from . import checks
    from dem.runfolder import read_chunks

    out = {}
    out["volume"] = checks.volume_check(prof)
    if rf.chunks is not None:
        lo, hi = int(prof.block_steps[0, 0]), int(prof.block_steps[-1, 1])
        out["chunks"] = checks.chunks_check(prof, read_chunks(rf.chunks), (lo, hi))
    yb, yt = rf.y_walls
    if rf.walls is not None and prof.has_stress and yb is not None and yt is not None:
        dt = rf.dt
        t_min = prof.block_steps[0, 0] * dt if dt else None
        t_max = prof.block_steps[-1, 1] * dt if dt else None
        walls = rf.wall_tractions(t_min, t_max)
        if len(walls["fx_top"]) == 0:
            walls = rf.wall_tractions()
        out["momentum"] = checks.momentum_check(prof, walls, yb, yt)
    return out


# ---------------------------------------------------------------------- compare
def cmd_compare(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .compare import compare_run, markdown_table, plot_runs, to_json
    from dem.runfolder import RunFolder

    from theory import solve
    from theory.modelfile import load, solve_kwargs

    spec = load(args.model) if args.model else None
    folders = [RunFolder.open(r) for r in args.runs]       # refuse unfinished runs before any work
    for rf in folders:
        solve_kwargs(spec, rf.scene)                        # ... and a model of another material
    comps = []
    for rf in folders:
        kw = {"bin_width": args.bin_width} if args.bin_width else {}
        sol = solve(rf.scene.case, rf.scene.U, **solve_kwargs(spec, rf.scene)) if spec else None
        comps.append(compare_run(rf, solution=sol, wall_offset=args.wall_offset, **kw))
    out = Path(args.out) if args.out else (folders[0].path / "comparison" if len(folders) == 1 else Path("comparison"))
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for rf, c in zip(folders, comps):
        ax = c.plot()
        name = f"profiles-{rf.path.name}.png"
        ax.figure.savefig(out / name, dpi=120, bbox_inches="tight")
        plt.close(ax.figure)
        written.append(str(out / name))
    curves = _theory_curves(folders, spec)
    axes = plot_runs(comps, curves)
    axes[0].figure.savefig(out / "runs.png", dpi=120, bbox_inches="tight")
    plt.close(axes[0].figure)
    written.append(str(out / "runs.png"))
    md = "# DEM against theory\n\n" + (f"Theory with the model file {spec.path}.\n\n" if spec else "") \
        + markdown_table(comps) + "\n" + _tolerance_note()
    (out / "comparison.md").write_text(md)
    (out / "comparison.json").write_text(to_json([c.to_dict() for c in comps]) + "\n")
    written += [str(out / "comparison.md"), str(out / "comparison.json")]
    if args.json:
        obj = {"runs": [c.to_dict() for c in comps], "files": written, "ok": all(c.ok for c in comps)}
        if len(comps) == 1:   # one run: its walls and energy blocks at the top (the contract of issue 11)
            obj.update(walls=comps[0].walls, energy=comps[0].energy)
        print(to_json(obj))
    else:
        print(md)
        print("wrote " + ", ".join(written))
    return EXIT_OK


def _tolerance_note() -> str:
    from .compare import TOLERANCES

    lines = ["Tolerances:", ""]
    for k, (v, what) in TOLERANCES.items():
        lines.append(f"- {what}: {v:g}")
    lines.append("")
    lines.append("The theory's boundaries sit at the planes tangent to the wall spheres (centre planes "
                 "+- d/2); delta_DEM is the centre-plane gap less one diameter.")
    return "\n".join(lines) + "\n"


def _theory_curves(folders, spec=None):
    """Theory s/p and delta against U for each distinct material/geometry among the runs."""
    import numpy as np

    from theory import sweep
    from theory.modelfile import solve_kwargs

    groups = {}
    for rf in folders:
        s = rf.scene
        key = (s.case, tuple(sorted(s.theory_params().items())))
        groups.setdefault(key, (rf.scene, []))[1].append(s.U)
    curves = {}
    for (case, params), (scene, Us) in groups.items():
        lo, hi = max(min(Us) * 0.5, 0.05), max(Us) * 1.5
        grid = np.geomspace(lo, hi, 25)
        sols = sweep(case, list(grid), **solve_kwargs(spec, scene))
        ok = [s for s in sols if s.converged]
        if ok:
            label = case + "".join(f" {k}={v:.3g}" for k, v in params if k in ("H", "psi"))
            curves[label] = (np.array([s.U for s in ok]), np.array([s.stress_ratio for s in ok]),
                             np.array([s.thickness for s in ok]))
    return curves


# ---------------------------------------------------------------------- calibrate
def cmd_calibrate(args) -> int:
    from .calibrate import calibrate_runs
    from .calibrate_ss import calibrate_homogeneous
    from .compare import to_json
    from .homogeneous import run_case

    cases = {r: run_case(r) for r in dict.fromkeys(args.runs + args.holdout)}   # refuse unfinished runs first
    ss = [r for r in args.runs if cases[r] == "SS"]
    bb = [r for r in args.runs if cases[r] != "SS"]
    if any(cases[r] != "SS" for r in args.holdout):
        raise ParameterError("--holdout", [r for r in args.holdout if cases[r] != "SS"], "must be SS runs")
    out = Path(args.out) if args.out else Path("calibration")
    if ss:
        result = calibrate_homogeneous(ss, holdout=args.holdout, free=args.free)
        if bb:
            result.bb_rows = _bb_before_after(bb, result.fit.model, args.bin_width)
        files = result.write(out)
        v = result.verdicts()
        if args.json:
            print(to_json({**result.to_dict(), "files": files}))
        else:
            f = result.fit
            print("SS calibration: " + ", ".join(f"{n} = {x:.5g} ± {e:.2g}" for n, x, e in zip(f.names, f.values, f.se))
                  + f"; chi2/dof {f.chi2_reduced:.3g}; issue 9's bar {'met' if v['met'] else 'not met'}")
            print("wrote " + ", ".join(files))
        return EXIT_OK
    if args.holdout or args.free:
        raise ParameterError("--holdout/--free", None, "apply to SS runs; these runs are all wall-bounded (BB)")
    names = [n.strip() for n in args.f0_params.split(",") if n.strip()]
    result = calibrate_runs(args.runs, bin_width=args.bin_width, f0_params=names)
    files = result.write(out)    # as before: no model.toml from these weaker data
    if args.json:
        print(to_json({**result.to_dict(), "data": "BB (core bins: weaker data)", "files": files}))
    else:
        print("BB calibration (core bins of wall-bounded runs: weaker data; SS runs measure the bulk)")
        print(result.report())
        print("wrote " + ", ".join(files))
    return EXIT_OK


def _bb_before_after(runs, model, bin_width) -> list:
    """s/p and delta of BB runs with the paper's forms and with the SS-calibrated ones."""
    from theory import solve

    from .compare import compare_run
    from .extract import extract_run
    from dem.runfolder import RunFolder

    from theory.modelfile import spec_of

    spec = spec_of(model)
    rows = []
    for r in runs:
        rf = RunFolder.open(r)
        spec.check_material(rf.scene.e, rf.scene.epsilon, where=rf.path.name)
        prof = extract_run(rf, bin_width=bin_width)
        c0 = compare_run(rf, prof)
        params = {k: v for k, v in rf.scene.theory_params().items() if k in ("psi", "H")}
        sol = solve(rf.scene.case, rf.scene.U, model=model, **params)
        c1 = compare_run(rf, prof, solution=sol) if sol.converged else None
        for i, row in enumerate(c0.rows):
            if row["quantity"] not in ("s/p", "delta/d"):
                continue
            after = c1.rows[i] if c1 else {"theory": math.nan, "distance": math.nan}
            rows.append({"run": rf.path.name, "quantity": row["quantity"], "dem": row["dem"],
                         "theory_before": row["theory"], "theory_after": after["theory"],
                         "before": row["distance"], "after": after["distance"]})
    return rows
