"""DEM benchmarks: LAMMPS throughput, harness overhead, wall time to 1 % on s/p.

    python benchmarks/bench_dem.py [--out runs/bench] [--skip-throughput]

1. LAMMPS throughput (particle-steps per second) on 1 and 2 ranks for the default small case
   (inputs/dem-bb-small.toml: BB, H = 10, U = 1, ~1000 flowing spheres): the deck run by hand
   for 20 time units of preparation and 5 of shear; the rate is taken from LAMMPS's own
   "Loop time" lines of the shear segments.
2. Wall time to reach a relative standard error of 1 % on s/p with the harness, 2 ranks.
3. The harness's overhead: the same deck run by hand with the shear and production times the
   harness ended up with, compared per time step of the whole run (fastest of --repeat pairs),
   and the harness's own CPU time.

Prints its numbers; the machine's load average is printed too (other jobs on the machine slow
MPI runs a lot: MPICH ranks busy-wait).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dem import plan, run, write_deck  # noqa: E402
from dem.runner import find_executable  # noqa: E402
from theory.scene import Scene  # noqa: E402

SMALL = ROOT / "inputs" / "dem-bb-small.toml"


def by_hand(folder: Path, np_: int, **var) -> tuple[float, str]:
    cmd = [find_executable("mpirun"), "-np", str(np_), find_executable("lmp"), "-in", "deck.in", "-log", "log.lammps"]
    for k, v in var.items():
        cmd += ["-var", k, str(v)]
    t0 = time.monotonic()
    r = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    wall = time.monotonic() - t0
    if r.returncode:
        raise SystemExit(f"LAMMPS failed: {r.stdout[-2000:]}")
    return wall, (folder / "log.lammps").read_text()


def loop_rate(log: str, phase: str) -> tuple[float, int]:
    """particle-steps per second over the `run` commands of a phase (from 'Loop time' lines)."""
    cur, t, work, steps = None, 0.0, 0.0, 0
    for line in log.splitlines():
        m = re.match(r"SHEARBAND phase (\w+)", line)
        if m:
            cur = m.group(1)
        m = re.match(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", line)
        if m and cur == phase:
            t += float(m.group(1))
            work += int(m.group(3)) * int(m.group(4))
            steps += int(m.group(3))
    return work / t, steps


def fresh(folder: Path, scene: Scene) -> Path:
    shutil.rmtree(folder, ignore_errors=True)
    return write_deck(scene, folder, exact=True).parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench"))
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--repeat", type=int, default=2, help="harness/by-hand pairs for the overhead (default 2)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    scene = Scene.load(SMALL)
    print(f"load average at start: {os.getloadavg()}")
    if not args.skip_throughput:
        for np_ in (1, 2):
            folder = fresh(out / f"throughput-np{np_}", scene)
            wall, log = by_hand(folder, np_, t_prep=20, t_shear=5, t_prod=0)
            rate, steps = loop_rate(log, "shear")
            print(f"throughput, {np_} rank(s): {rate:.3e} particle-steps/s  ({steps} shear steps; whole run {wall:.1f} s)")

    # harness, to 1 % on s/p; then the same deck by hand with the harness's shear and
    # production times.  Other jobs on the machine make single timings noisy, so the pair is
    # run `--repeat` times, alternating, and the fastest of each kind is compared per step.
    t0 = time.monotonic()
    plan(scene)
    t_plan = time.monotonic() - t0
    print(f"planning the deck (wall arrays by Monte Carlo, part of every fresh run): {t_plan:.2f} s")
    per_h, per_h_run, per_b, cpu = [], [], [], []
    for k in range(args.repeat):
        folder = out / f"harness-{k}"
        shutil.rmtree(folder, ignore_errors=True)
        t0 = time.monotonic()
        s = run(scene, folder, np=2, progress=False, exact=True)
        wall_h = time.monotonic() - t0
        sp = s["stress_ratio"]
        print(f"harness, 2 ranks: s/p = {sp['mean']:.4f} +- {sp['se']:.4f} (relative {sp['se'] / sp['mean']:.4f}), "
              f"stop: {s['stop_reason']}, t_steady = {s['t_steady']:.1f}, t_production = {s['t_production']:.1f}, "
              f"{s['steps']} steps, wall time to the target {wall_h:.1f} s (target < 90 s); "
              f"harness CPU {s['harness_cpu_s']:.2f} s", flush=True)
        t_shear = s["t_steady"] - s["t_shear_begin"]
        folder_h = fresh(out / f"hand-{k}", scene)
        wall_b, log = by_hand(folder_h, 2, t_shear=f"{t_shear - 0.5:.6f}", t_prod=f"{s['t_production'] - 0.5:.6f}")
        steps_b = int(re.findall(r"SHEARBAND done step (\d+)", log)[-1])
        print(f"by hand, 2 ranks: {steps_b} steps, wall time {wall_b:.1f} s", flush=True)
        per_h.append(wall_h / s["steps"])
        per_h_run.append((wall_h - t_plan) / s["steps"])
        per_b.append(wall_b / steps_b)
        cpu.append(s["harness_cpu_s"] / wall_h)
    print(f"harness overhead per step (fastest of {args.repeat} each): {100 * (min(per_h) / min(per_b) - 1):+.2f} % "
          f"including the deck's planning, {100 * (min(per_h_run) / min(per_b) - 1):+.2f} % for running the deck "
          f"(target < 3 %); the harness's own CPU use: {100 * max(cpu):.2f} % of one core")
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
