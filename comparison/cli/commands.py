"""The comparison's subcommands of ``shearband``: ``extract``, ``compare``, ``calibrate``, ``bands``.

Registered by :func:`comparison.cli.main`.  Heavy imports (MDAnalysis, h5py, matplotlib, the
solver) happen inside the commands, so that ``shearband solve`` stays quick.  Bad input raises a
ParameterError (exit code 2); a failure of the work another ShearbandError (exit code 1).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from comparison.cli.theory import EXIT_OK, add_model_argument, add_output, positive_float as _positive, positive_int as _pos_int
from theory.kit.errors import ParameterError
from theory.kit.tomlfile import check_range
from theory.kit.files import atomic_write, make_folder, save_figure
from theory.kit.numfmt import to_error

from comparison.bb.compare import MAX_WALL_OFFSET, WALL_OFFSET
from theory.kit.numfmt import to_json
from dem.runfolder import RunFolder
from comparison.measure.extract import check_bb_run, check_run_bins
from theory.kit.errors import FileWriteError
from comparison.measure.consistency import run_checks
from comparison.measure.extract import RUN_FLOW_TYPES, Extraction, extract_run
from theory.kit.scene import Scene
from theory import solve
from theory.modelfile import load, solve_kwargs
from theory.uncertainty import solution_se
from comparison.bb.compare import compare_run, markdown_table, plot_runs, tolerance_lines
from theory.curves import against_u, u_grid
from comparison.bb.calibrate_bins import calibrate_runs
from comparison.ss.calibrate import calibrate_homogeneous
from comparison.bb.walllaw import calibrate_walls, write_report
from comparison.ss.fit import run_case
from theory.modelfile import spec_of
from comparison.bb.bands import BIN_WIDTH, CENTRE, GROUPS, RATE_FRACTION, SMOOTH
from comparison.bb.bands import analyse, check_same_flow
from comparison.bb.bands.report import markdown, plot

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


def add_run_folders(p: argparse.ArgumentParser, help: str | None = None) -> None:
    """The ``RUN_DIR`` positional (``args.runs``) of every command that reads finished run folders."""
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help=help)


def open_bb_runs(paths, command: str, bin_width=None) -> list:
    """The finished BB run folders ``paths`` of ``command``, every one checked before any work:
    finished, of case BB, and wide enough for ``bin_width`` (when given)."""


    folders = [RunFolder.open(p) for p in paths]
    for rf in folders:
        check_bb_run(rf, command)
        check_run_bins(rf, bin_width)
    return folders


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
    p.add_argument("--flow-types", dest="flow_types", type=_types,
                   help="atom types of the flowing spheres (default: 1 for a run folder or a --scene, as dem "
                        "writes them; every type of a bare dump)")
    add_reader_argument(p)
    p.add_argument("--dt", type=_positive("--dt"), help="LAMMPS time step (a run folder's summary gives it)")
    p.add_argument("--diameter", type=_positive("--diameter"), help="sphere diameter, for a dump without radius")
    p.add_argument("--density", type=_positive("--density"), help="particle density, for a dump without mass")
    p.add_argument("--scene", help="scene TOML of bare dumps (a run folder has its own)")
    add_output(p, cmd_extract, out="HDF5 file to write (default RUN/profiles.h5, or profiles.h5 here)")

    p = subparsers.add_parser("compare", help="solve the theory for run folders' scenes and compare with the DEM")
    add_run_folders(p)
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), help="slab width in d (default 0.25)")
    p.add_argument("--wall-offset", dest="wall_offset", type=float, default=WALL_OFFSET,
                   help=f"theory boundary above the wall-sphere centre plane, in d (default {WALL_OFFSET:g})")
    add_model_argument(p)
    add_output(p, cmd_compare, out="output folder (default RUN/comparison, or comparison/ for several runs)")

    p = subparsers.add_parser("calibrate", help="measure g0, f2, f0 in homogeneous-shear (SS) runs (or, weaker, "
                              "in the core bins of BB runs); fit the g0 and f0 forms; write model.toml")
    add_run_folders(p)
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

    _register_bands(subparsers)


# ---------------------------------------------------------------------- extract
def check_writable(path: Path) -> None:
    """Refuse, before any work, a file that cannot be written: its folder is made if needed and
    must be writable (a FileWriteError, exit code 1)."""
    import os


    folder = make_folder(Path(path).parent)
    if not os.access(folder, os.W_OK):
        raise FileWriteError(path, f"the folder {folder} is not writable")


def cmd_extract(args) -> int:

    if args.flow == args.axis:
        raise ParameterError("--flow", args.flow, f"must differ from --axis {args.axis}")
    ins = [Path(p) for p in args.inputs]
    common = dict(bin_width=args.bin_width, axis=args.axis, flow=args.flow, block_frames=args.block_frames,
                  mean_window=args.mean_window, reader=args.reader)
    if args.flow_types is not None:
        common["flow_types"] = args.flow_types
    out = Path(args.out) if args.out else (ins[0] / "profiles.h5" if len(ins) == 1 and ins[0].is_dir()
                                           else Path("profiles.h5"))
    run_folder = len(ins) == 1 and ins[0].is_dir()
    if run_folder:
        (rf,) = open_bb_runs(ins, "extract", args.bin_width)
        if args.scene:
            raise ParameterError("--scene", args.scene, "a run folder has its own scene.toml")
    else:
        for p in ins:
            if p.is_dir():
                raise ParameterError("inputs", str(p), "give one run folder, or dump files (not both)")
        scene = None
        if args.scene:

            scene = Scene.load(args.scene)
            common.setdefault("flow_types", RUN_FLOW_TYPES)   # a scene's dumps are dem's: flow type 1
        extraction = Extraction(ins, contacts=args.contacts, dt=args.dt, diameter=args.diameter,
                                density=args.density, meta={"scene_hash": scene.hash if scene else ""}, **common)
    check_writable(out)                                # before any work
    checks = {}
    if run_folder:
        kw = dict(common)
        for k in ("dt", "diameter", "density"):
            if getattr(args, k) is not None:
                kw[k] = getattr(args, k)
        if args.contacts:
            kw["contacts"] = args.contacts
        prof = extract_run(rf, **kw)
        scene = rf.scene
        checks = run_checks(prof, rf)
    else:
        prof = extraction.run().results
    attrs = {"checks": json.dumps(checks, default=str)}
    if scene is None:
        attrs.update(scene="", scene_hash="")
    prof.to_hdf5(out, attrs, scene=scene)
    rows = prof.table()
    types = prof.settings["flow_types"]
    how = "--flow-types" if args.flow_types is not None else (
        "every type of the dump" if scene is None else "the flowing spheres of dem's runs")
    if args.json:
        print(to_json({"hdf5": str(out), "bin_width": prof.bin_width, "axis": args.axis, "n_frames": prof.n_frames,
                       "flow_types": types, "flow_types_from": how,
                       "n_blocks": prof.n_blocks, "scene_hash": scene.hash if scene else "", "has_stress": prof.has_stress,
                       "checks": checks, "bins": rows}))
    else:
        print(f"{prof!r} -> {out}")
        print(f"binned atom types: {', '.join(map(str, types))} ({how})")
        names = ("nu", "u", "T", "sigma_xy", "sigma_yy")
        print(f"{'y':>8} " + " ".join(f"{n:>10} {'+-':>8}" for n in names))
        for r in rows:
            if r["nu"]:
                print(f"{r['y']:8.3f} " + " ".join("{:>10} {:>8}".format(*to_error(r[n], r[n + "_se"])) for n in names))
        for name, c in checks.items():
            print(f"check {name}: {'ok' if c.get('ok') else ('n/a' if c.get('ok') is None else 'FAILED')} "
                  f"{json.dumps({k: v for k, v in c.items() if k != 'ok'}, default=str)}")
    return EXIT_OK


# ---------------------------------------------------------------------- compare
def cmd_compare(args) -> int:
    import matplotlib

    matplotlib.use("Agg")



    check_range("--wall-offset", args.wall_offset, 0, MAX_WALL_OFFSET, lo_open=False, hi_open=False,
                why="d above the wall spheres' centre plane: from that plane to a sphere resting on their tops")
    spec = load(args.model) if args.model else None
    folders = open_bb_runs(args.runs, "compare", args.bin_width)   # refuse unfinished runs before any work
    for rf in folders:
        solve_kwargs(spec, rf.scene)                        # ... and a model of another material
    comps = []
    for rf in folders:
        kw = {"bin_width": args.bin_width} if args.bin_width else {}
        sol = solve(rf.scene.case, rf.scene.U, **solve_kwargs(spec, rf.scene)) if spec else None
        errors = solution_se(spec, rf.scene) or None if spec else None     # the calibrated theory's errors
        comps.append(compare_run(rf, solution=sol, wall_offset=args.wall_offset, theory_se=errors, **kw))
    out = Path(args.out) if args.out else (folders[0].path / "comparison" if len(folders) == 1 else Path("comparison"))
    make_folder(out)
    written = []
    for rf, c in zip(folders, comps):
        ax = c.plot()
        name = f"profiles-{rf.path.name}.png"
        save_figure(ax.figure, out / name)
        written.append(str(out / name))
    curves = _theory_curves(folders, spec)
    axes = plot_runs(comps, curves)
    save_figure(axes[0].figure, out / "runs.png")
    written.append(str(out / "runs.png"))
    walls_notes = "".join(f"- walls of {rf.path.name}: {spec.walls_note(rf.scene)}\n" for rf in folders) if spec else ""
    md = ("# DEM against theory\n\n" + (f"Theory with the model file {spec.path}.\n\n{walls_notes}\n" if spec else "")
          + markdown_table(comps) + "\n" + "\n".join(tolerance_lines()) + "\n")
    atomic_write(out / "comparison.md", md)
    atomic_write(out / "comparison.json", to_json([c.to_dict() for c in comps]) + "\n")
    written += [str(out / "comparison.md"), str(out / "comparison.json")]
    obj = {"runs": [c.to_dict() for c in comps], "files": written, "ok": all(c.ok for c in comps)}
    if len(comps) == 1:   # one run: its walls and energy blocks at the top (what other tools read)
        obj.update(walls=comps[0].walls, energy=comps[0].energy)
    show(args, obj, md, written)
    return EXIT_OK


def _theory_curves(folders, spec=None):
    """Theory s/p and delta against U for each distinct material/geometry among the runs."""

    groups = {}
    for rf in folders:
        s = rf.scene
        key = (s.case, tuple(sorted(s.theory_params().items())))
        groups.setdefault(key, (s, []))[1].append(s.U)
    curves = {}
    for (case, params), (scene, Us) in groups.items():
        curve = against_u(case, u_grid(Us, floor=(0.05, 0.0)), **solve_kwargs(spec, scene))
        if curve["U"]:
            curves[case + "".join(f" {k}={v:.3g}" for k, v in params if k in ("H", "psi"))] = curve
    return curves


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
    import math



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


# ---------------------------------------------------------------------- bands
def _register_bands(subparsers) -> None:

    p = subparsers.add_parser("bands", help="band thickness of BB runs (central bed or not) against U, "
                              "beside the theory's BE bands and the paper's slopes")
    add_run_folders(p, "finished dem run folders (same H and material)")
    p.add_argument("--groups", type=_pos_int("--groups"), default=GROUPS,
                   help=f"time groups of production for the standard errors (default {GROUPS})")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), default=BIN_WIDTH,
                   help=f"slab width in d (default {BIN_WIDTH:g})")
    p.add_argument("--start", type=float, default=0.0,
                   help="measure from this time on (or the start of production, if later; default 0)")
    p.add_argument("--rate-fraction", dest="rate_fraction", type=float, default=RATE_FRACTION,
                   help=f"bed where du/dy is below this fraction of its wall value (default {RATE_FRACTION:g})")
    p.add_argument("--smooth", type=_positive("--smooth"), default=SMOOTH,
                   help=f"window of the shear rate and the nu running mean, d (default {SMOOTH:g})")
    p.add_argument("--centre", type=_positive("--centre"), default=CENTRE,
                   help=f"half-width of the central window, d (default {CENTRE:g})")
    add_output(p, cmd_bands, out="folder for bands.md, bands.json, bands.png, bands-profiles.png (default out/bands)",
               default="out/bands")


def cmd_bands(args) -> int:
    import math


    if args.groups < 2:
        raise ParameterError("--groups", args.groups, "must be an integer >= 2")
    if not (math.isfinite(args.start) and args.start >= 0):
        raise ParameterError("--start", args.start, "must be a finite time >= 0")
    if not (0 < args.rate_fraction < 1):
        raise ParameterError("--rate-fraction", args.rate_fraction, "must lie in (0, 1)")
    folders = open_bb_runs(args.runs, "bands", args.bin_width)   # refuse unfinished runs before any work
    check_same_flow(folders)
    out = Path(args.out)
    make_folder(out)
    res = analyse(folders, groups=args.groups, bin_width=args.bin_width, start=args.start,
                  rate_fraction=args.rate_fraction, smooth=args.smooth, centre=args.centre, cache_dir=out)
    md = markdown(res)
    atomic_write(out / "bands.md", md)
    atomic_write(out / "bands.json", to_json(res) + "\n")
    plot(res, out / "bands.png", out / "bands-profiles.png")
    files = [str(out / n) for n in ("bands.md", "bands.json", "bands.png", "bands-profiles.png")]
    show(args, {"files": files, **res}, md, files)
    return EXIT_OK
