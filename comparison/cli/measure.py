"""``shearband extract``: LAMMPS dumps (or a run folder) binned into profiles across the gap."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from comparison.cli.common import EXIT_OK, add_output, add_reader_argument, check_writable, open_bb_runs
from comparison.cli.common import positive_float as _positive
from comparison.cli.common import positive_int as _pos_int
from comparison.measure.consistency import run_checks
from comparison.measure.extract import RUN_FLOW_TYPES, Extraction, extract_run
from theory.kit.errors import ParameterError
from theory.kit.numfmt import to_error, to_json
from theory.kit.scene import Scene


def _types(text):
    try:
        return tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--flow-types must be integers separated by commas (got {text!r})") from None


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
