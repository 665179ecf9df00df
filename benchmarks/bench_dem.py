"""DEM benchmarks: LAMMPS throughput, wall time to 1 % on s/p, the harness's overhead.

    python benchmarks/bench_dem.py [--out runs/bench] [--skip-throughput] [--repeat 3]

Run it on an otherwise idle machine (MPICH ranks busy-wait: any other job slows an MPI run a
lot); the load average is printed at the start and the end.

1. LAMMPS throughput (particle-steps per second) on 1 and 2 ranks for the default small case
   (inputs/dem-bb-small.toml: BB, H = 10, U = 1, ~1000 flowing spheres): the deck run by hand
   for 20 time units of preparation and 5 of shear; the rate is taken from LAMMPS's own
   "Loop time" lines of the shear segments.
2. Wall time to reach a relative standard error of 1 % on s/p with the harness, 2 ranks.
3. The harness's overhead against the same deck run by hand with the shear and production times
   the harness ended up with (the same steps: runs are deterministic), interleaved
   (harness, by hand, harness, by hand, ...; `--repeat` pairs after the run of 2.) so that a
   drift of the machine's speed hits both alike.  Three measures, per time step:
   - LAMMPS's own loop time (the "Loop time of ... for N steps" lines, start-up excluded);
   - the LAMMPS processes' wall time (mpirun start to exit: start-up, restart files and the
     handshake's waits included);
   - end to end: `dem.run` against writing the deck and running it by hand (the harness also
     plans the walls and writes the summary).
   Each is given as the ratio of the medians, the spread as the range of the ratios of
   neighbouring runs (each harness run against the by-hand runs just before and after it), and
   as the ratio of the fastest of each kind (another job on the machine only ever slows a run
   down, so the fastest runs are the least disturbed).  The handshake's own cost is counted
   apart: how often LAMMPS had to sleep at a segment boundary for control.in (LAMMPS echoes the
   commands it runs to its log), each sleep 0.001 s plus a fork.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dem import plan, run, write_deck  # noqa: E402
from dem.process import find_executable  # noqa: E402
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


def loop_time(log: str, phase: str | None = None) -> tuple[float, int, int]:
    """(seconds, steps, particle-steps) of the `run` commands of a phase (all phases if None),
    from LAMMPS's "Loop time" lines."""
    cur, t, work, steps = None, 0.0, 0, 0
    for line in log.splitlines():
        m = re.match(r"SHEARBAND phase (\w+)", line)
        if m:
            cur = m.group(1)
        m = re.match(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", line)
        if m and (phase is None or cur == phase):
            t += float(m.group(1))
            work += int(m.group(3)) * int(m.group(4))
            steps += int(m.group(3))
    return t, steps, work


def fresh(folder: Path, scene: Scene) -> Path:
    shutil.rmtree(folder, ignore_errors=True)
    return write_deck(scene, folder, exact=True).parent


def _ratios(kinds: list[str], values: list[float]) -> list[float]:
    """harness / by hand for each pair of neighbouring runs of different kinds."""
    return [(values[i] / values[i + 1]) if kinds[i] == "harness" else (values[i + 1] / values[i])
            for i in range(len(kinds) - 1) if kinds[i] != kinds[i + 1]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench"))
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="by-hand/harness pairs after the first harness run (default 3)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        raise SystemExit("bench_dem.py: --repeat must be at least 1")
    out = Path(args.out)
    scene = Scene.load(SMALL)
    print(f"load average at start: {os.getloadavg()}")
    if not args.skip_throughput:
        for np_ in (1, 2):
            folder = fresh(out / f"throughput-np{np_}", scene)
            wall, log = by_hand(folder, np_, t_prep=20, t_shear=5, t_prod=0)
            t, steps, work = loop_time(log, "shear")
            print(f"throughput, {np_} rank(s): {work / t:.3e} particle-steps/s  ({steps} shear steps; whole run {wall:.1f} s)")

    t0 = time.monotonic()
    plan(scene)
    print(f"planning the deck (wall arrays by Monte Carlo, part of every fresh run): {time.monotonic() - t0:.2f} s")
    runs = []  # (kind, steps, loop s, lammps wall s, end-to-end s)
    waits = []  # (sleeps, control.in reads) of each harness run
    s0 = None
    for k in range(2 * args.repeat + 1):
        if k % 2 == 0:
            folder = out / f"harness-{k // 2}"
            shutil.rmtree(folder, ignore_errors=True)
            t0 = time.monotonic()
            s = run(scene, folder, np=2, progress=False, exact=True)
            e2e = time.monotonic() - t0
            text = (folder / "log.lammps").read_text()
            t, steps, _ = loop_time(text)
            runs.append(("harness", s["steps"], t, s["wall_time_s"], e2e))
            waits.append((len(re.findall(r"^shell sleep", text, re.M)), len(re.findall(r"^include +control.in", text, re.M))))
            sp = s["stress_ratio"]
            print(f"harness, 2 ranks: s/p = {sp['mean']:.4f} +- {sp['se']:.4f} (relative {sp['se'] / sp['mean']:.4f}), "
                  f"stop: {s['stop_reason']}, t_steady = {s['t_steady']:.2f}, t_production = {s['t_production']:.2f}, "
                  f"{s['steps']} steps; wall time to the target {e2e:.1f} s (target < 90 s), LAMMPS {s['wall_time_s']:.1f} s, "
                  f"loop {t:.1f} s; harness CPU {s['harness_cpu_s']:.2f} s; load {os.getloadavg()[0]:.2f}", flush=True)
            if s0 is None:
                s0 = s
            elif s["steps"] != s0["steps"] or s["stress_ratio"] != s0["stress_ratio"]:
                print("WARNING: two harness runs of the scene differ (the handshake should make them identical)")
        else:
            t0 = time.monotonic()
            folder = fresh(out / f"hand-{k // 2}", scene)
            t_shear = s0["t_steady"] - s0["t_shear_begin"]
            wall, log = by_hand(folder, 2, t_shear=f"{t_shear - 0.5:.6f}", t_prod=f"{s0['t_production'] - 0.5:.6f}")
            e2e = time.monotonic() - t0
            steps = int(re.findall(r"SHEARBAND done step (\d+)", log)[-1])
            t, _, _ = loop_time(log)
            runs.append(("by hand", steps, t, wall, e2e))
            print(f"by hand, 2 ranks: {steps} steps{'' if steps == s0['steps'] else ' (NOT the harness steps)'}; "
                  f"LAMMPS {wall:.1f} s, loop {t:.1f} s, with the deck written {e2e:.1f} s; "
                  f"load {os.getloadavg()[0]:.2f}", flush=True)
    kinds = [r[0] for r in runs]
    print(f"harness overhead per time step ({args.repeat + 1} harness and {args.repeat} by-hand runs, interleaved; "
          "ratio of the medians, range of neighbouring pairs):")
    for name, col in (("LAMMPS loop time", 2), ("LAMMPS wall time", 3), ("end to end", 4)):
        per = [r[col] / r[1] for r in runs]
        h = statistics.median(v for v, kd in zip(per, kinds) if kd == "harness")
        b = statistics.median(v for v, kd in zip(per, kinds) if kd == "by hand")
        rs = _ratios(kinds, per)
        hf = min(v for v, kd in zip(per, kinds) if kd == "harness")
        bf = min(v for v, kd in zip(per, kinds) if kd == "by hand")
        print(f"  {name:17s}: harness {1e6 * h:.1f} us/step, by hand {1e6 * b:.1f} us/step: {100 * (h / b - 1):+.2f} % "
              f"(pairs {100 * (min(rs) - 1):+.2f} .. {100 * (max(rs) - 1):+.2f} %); fastest of each {1e6 * hf:.1f} and "
              f"{1e6 * bf:.1f} us/step: {100 * (hf / bf - 1):+.2f} %")
    print("  target < 3 %")
    print(f"  handshake: LAMMPS slept {', '.join(str(w) for w, _ in waits)} times at "
          f"{', '.join(str(n) for _, n in waits)} segment boundaries (0.001 s + a fork each; the harness had "
          "answered before LAMMPS first looked at all the others)")
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
