"""The subcommands on BB runs: ``compare`` (theory against DEM profiles and verdicts),
``decompose`` (the theory-DEM gap split into the bulk's and the walls' shares) and ``bands``
(band thickness against U)."""

from __future__ import annotations

import math
from pathlib import Path

from comparison.bb import decompose
from comparison.bb.bands import BIN_WIDTH, CENTRE, GROUPS, RATE_FRACTION, SMOOTH, analyse, check_same_flow
from comparison.bb.bands import report as bands_report
from comparison.bb.compare import MAX_WALL_OFFSET, WALL_OFFSET, compare_run, markdown_table, plot_runs, tolerance_lines
from comparison.cli.common import EXIT_OK, add_model_argument, add_output, add_run_command, open_bb_runs, show
from comparison.cli.common import positive_float as _positive
from comparison.cli.common import positive_int as _pos_int
from theory import solve_scene
from theory.curves import against_u, u_grid
from theory.kit.errors import ParameterError
from theory.kit.files import atomic_write, make_folder, save_figure
from theory.kit.numfmt import to_json
from theory.kit.tomlfile import check_range
from theory.modelfile import load, solve_kwargs
from theory.uncertainty import solution_se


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
        sol = solve_scene(rf.scene, spec) if spec else None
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


# ---------------------------------------------------------------------- bands
def cmd_bands(args) -> int:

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
    md = bands_report.markdown(res)
    atomic_write(out / "bands.md", md)
    atomic_write(out / "bands.json", to_json(res) + "\n")
    bands_report.plot(res, out / "bands.png", out / "bands-profiles.png")
    files = [str(out / n) for n in ("bands.md", "bands.json", "bands.png", "bands-profiles.png")]
    show(args, {"files": files, **res}, md, files)
    return EXIT_OK


def cmd_decompose(args) -> int:
    folders = open_bb_runs(args.runs, "decompose")    # refuse unfinished and SS runs before any work
    model, model_name, spec = None, "", None
    if args.model:
        spec = load(args.model)
        for rf in folders:
            spec.check_material(rf.scene.e, rf.scene.epsilon, where=rf.path.name)
        model, model_name = spec.model(), str(args.model)
    results = []
    for k, rf in enumerate(folders, 1):
        print(f"[{k}/{len(folders)}] {rf.path.name} ...", flush=True)
        results.append(decompose.decompose_run(rf, model, args.slip, model_name=model_name,
                                     wall_law=spec.wall_law_for(rf.scene) if spec is not None else None))
    out = make_folder(args.out)   # after every run's decomposition: a refused run leaves no folder
    files = []
    for d in results:
        f = out / f"decomposition-{Path(d['folder']).name}.png"   # the run folder's name: one file a run
        decompose.plot(d, f)
        files.append(str(f))
    if len(results) > 1:
        decompose.plot_gaps(results, out / "decomposition-gaps.png")
        files.append(str(out / "decomposition-gaps.png"))
    md = "# Bulk or walls: the theory-DEM gap split\n\n" + decompose.markdown(results)
    atomic_write(out / "decomposition.md", md)
    atomic_write(out / "decomposition.json", to_json(results) + "\n")
    files += [str(out / "decomposition.md"), str(out / "decomposition.json")]
    show(args, {"runs": results, "files": files}, md, files)
    return EXIT_OK


def register(subparsers) -> None:
    p = add_run_command(subparsers, "compare", "solve the theory for run folders' scenes and compare with the DEM")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), help="slab width in d (default 0.25)")
    p.add_argument("--wall-offset", dest="wall_offset", type=float, default=WALL_OFFSET,
                   help=f"theory boundary above the wall-sphere centre plane, in d (default {WALL_OFFSET:g})")
    add_model_argument(p)
    add_output(p, cmd_compare, out="output folder (default RUN/comparison, or comparison/ for several runs)")

    p = add_run_command(subparsers, "decompose", "split the theory-DEM gap of BB runs into the bulk's and the walls' "
                        "(up to five solutions against the DEM)", runs="finished BB run folders")
    add_model_argument(p, "the calibrated bulk of (b) and (d); without it they are not available")
    p.add_argument("--slip", default="contact", choices=decompose.SLIPS,
                   help="measured slip imposed: contact-weighted (default) or the profile at the boundary plane")
    add_output(p, cmd_decompose, out="output folder (default decomposition/)", default="decomposition")

    p = add_run_command(subparsers, "bands", "band thickness of BB runs (central bed or not) against U, "
                        "beside the theory's BE bands and the paper's slopes",
                        runs="finished dem run folders (same H and material)")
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
