"""SS benchmarks: one homogeneous-shear run to 1 % on s/p, and the mu = 0.5 set.

    python benchmarks/bench_ss.py one [--np 2] [--out runs/bench-ss]
    python benchmarks/bench_ss.py set [--jobs 2] [--root runs/bench-ss-set]
    python benchmarks/bench_ss.py report RUN_DIR...

1. ``one``: ``shearband dem run --case SS --I 0.1 --mu 0.5 --n-spheres 1000 --target-se 0.01``
   on ``--np`` ranks (default 2), from scratch: wall time, CPU time of the LAMMPS ranks is not
   separated (the ranks busy-wait under MPICH), strains of shear and production, s/p and its error.
   Target: under 60 s on 2 idle cores.
2. ``set``: ``shearband sweep-dem inputs/ss-mu05-i*.toml --jobs 2 --np 1`` from scratch: the
   wall time of the whole set (target: under 30 minutes), then the report of 3.
3. ``report``: the rheology table (I, s/p, nu, T, P_yy with standard errors, regime), then per
   finished run folder, I, the strains of shear and production, the steps, the
   wall time, the steps per second and the stop reason, and which I dominates the sum.  The cost
   of a run is its steps, about (t_prep + strain/I) / dt with dt = t_c/50 fixed by the contact
   model: a unit of strain costs 1/I time units, so the lowest I dominates whenever it needs as
   many strains as the others.

The load average is printed at the start and the end: on a loaded machine the times are upper
bounds (say so beside any number taken from them).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

from benchmarks.common import ROOT, run_with_page


def _load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def one(args) -> None:
    from dem.cases import run
    from theory.kit.numfmt import format_pm
    from theory.kit.scene import Scene

    scene = Scene.from_mapping({"case": "SS", "name": "bench-ss-i0.1", "I": 0.1, "mu": 0.5,
                                "dem": {"n_spheres": 1000, "target_se": 0.01}})
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    print(_load())
    t0 = time.perf_counter()
    s = run(scene, out, np=args.np, progress=False)
    wall = time.perf_counter() - t0
    sp = s["stress_ratio"]
    print(f"SS I = 0.1, mu = 0.5, 1000 spheres, np = {args.np}: wall {wall:.1f} s (target 60 s); "
          f"s/p = {format_pm(sp['mean'], sp['se'])} ({100 * sp['se'] / sp['mean']:.2f} %), "
          f"strain of shear {s['strain_total'] - s['strain_production']:.2f} + production "
          f"{s['strain_production']:.2f}, {s['steps']} steps ({s['steps'] / wall:.0f} steps/s), stop: {s['stop_reason']}")
    print(_load())


def report(dirs) -> None:
    from comparison.pipeline.ss_sweep import render, row

    done = [Path(d) for d in dirs if (Path(d) / "summary.json").exists()]
    print(render([row(d.name, d, json.loads((d / "summary.json").read_text())) for d in done]))
    rows = []
    for d in dirs:
        f = Path(d) / "summary.json"
        if not f.exists():
            print(f"{d}: unfinished")
            continue
        s = json.loads(f.read_text())
        rows.append((s["scene"]["I"], s["scene"]["mu"], s["strain_total"] - s["strain_production"],
                     s["strain_production"], s["steps"], s["wall_time_s"], s["stop_reason"],
                     s["stress_ratio"]["se"] / s["stress_ratio"]["mean"], Path(d).name))
    rows.sort()
    total = sum(r[5] for r in rows)
    print("| run | I | mu | strain shear | strain production | steps | wall s | steps/s | s.e. s/p | stop |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for I, mu, ssh, spr, steps, wall, stop, rel, name in rows:
        print(f"| {name} | {I:g} | {mu:g} | {ssh:.2f} | {spr:.2f} | {steps} | {wall:.0f} | {steps / wall:.0f} | "
              f"{100 * rel:.2f} % | {stop} |")
    if rows:
        top = max(rows, key=lambda r: r[5])
        print(f"sum of the wall times {total:.0f} s ({total / 60:.1f} min) over {len(rows)} runs; the largest, "
              f"I = {top[0]:g} ({top[5]:.0f} s, {100 * top[5] / total:.0f} %): its {top[2] + top[3]:.1f} strains "
              f"cost {top[4]} steps")


def run_set(args) -> None:
    from comparison.pipeline.sweeps import run_sweep
    from theory.kit.scene import Scene

    scenes = [Scene.load(f) for f in sorted((ROOT / "inputs").glob("ss-mu05-i*.toml"))]
    shutil.rmtree(args.root, ignore_errors=True)
    print(_load())
    t0 = time.perf_counter()
    res = run_sweep(scenes, root=args.root, out=Path(args.root) / "sweep", jobs=args.jobs, np=1)
    wall = time.perf_counter() - t0
    print(f"mu = 0.5 set, {len(scenes)} scenes, --jobs {args.jobs}: wall {wall:.0f} s ({wall / 60:.1f} min, "
          f"target 30 min); failed: {len(res['failed'])}")
    print(_load())
    report([r["folder"] for r in res["rows"]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("one")
    a.add_argument("--np", type=int, default=2)
    a.add_argument("--out", default="runs/bench-ss")
    b = sub.add_parser("set")
    b.add_argument("--jobs", type=int, default=2)
    b.add_argument("--root", default="runs/bench-ss-set")
    c = sub.add_parser("report")
    c.add_argument("dirs", nargs="+")
    args = ap.parse_args()
    if args.what == "one":
        one(args)
    elif args.what == "set":
        run_set(args)
    else:
        report(args.dirs)


if __name__ == "__main__":
    run_with_page("bench-ss", "Homogeneous simple shear DEM: cost to its targets", main)
