"""DEM benchmarks: LAMMPS throughput, wall time to 1 % on s/p, the harness's overhead.

    python benchmarks/bench_dem.py [--out runs/bench] [--skip-throughput] [--repeat 3] [--np 2]
                                   [--only small|probe|verdict]

Run it on an otherwise idle machine (MPICH ranks busy-wait: any other job slows an MPI run a
lot); the load average is printed at the start, at each run and at the end.

1. LAMMPS throughput (particle-steps per second) on 1 and 2 ranks for the default small case
   (inputs/dem-bb-small.toml: BB, H = 10, U = 1, ~1000 flowing spheres): the deck run by hand
   for 20 time units of preparation and 5 of shear; the rate is taken from LAMMPS's own
   "Loop time" lines of the shear segments.
2. On two scenes, the default small one (production to 1 % on s/p) and a probe of about 300
   spheres and 306 000 steps, 12 to 25 s of LAMMPS on 2 idle ranks by machine (BB, H = 8, U = 1,
   36 d^2, 75 time units of production): `shearband dem run` against the same deck run by hand
   (`mpirun -np N lmp -in deck.in`) with the shear and production times the harness ended up
   with (the same steps: runs are deterministic), each on a folder where `shearband dem deck`
   wrote the deck, interleaved (harness, by hand, harness, by hand, ...; `--repeat` pairs after
   the first harness run) so that a drift of the machine's speed hits both alike.  Three
   measures, per time step:
   - LAMMPS's own loop time (the "Loop time of ... for N steps" lines, start-up excluded);
   - the LAMMPS processes' wall time (mpirun start to exit: start-up, restart files and the
     handshake's waits included);
   - end to end: the wall time of the `shearband dem run` command (its start-up, reading the
     walls back, the handshake, the summary) against that of mpirun by hand.
   Each is given as the ratio of the medians, the spread as the range of the ratios of
   neighbouring runs (each harness run against the by-hand runs just before and after it), and
   as the ratio of the fastest of each kind (another job on the machine only ever slows a run
   down, so the fastest runs are the least disturbed).  The handshake's own cost is counted
   apart: how often LAMMPS had to sleep at a segment boundary for control.in (LAMMPS echoes the
   commands it runs to its log), each sleep 0.001 s plus a fork; and the CPU time of the harness's
   own process, while LAMMPS ran and from its start to its exit (LAMMPS excluded): with two
   ranks on two cores, each second of it is taken from a rank.

3. The verdict of the main job's scene (inputs/validate-bb-small.toml: BB, H = 10, U = 1, 360
   flowing spheres, production to 1 % on s/p) on 1 and 2 ranks, the settings side by side:
   `shearband dem run` from scratch on each, one after the other, its particle-steps (all atoms,
   wall spheres included, times steps), wall time and s/p with its error and whether the run
   confirms it (`se_reliable`).  A run is deterministic for its scene and number of ranks, so the
   two are two realisations of the same scene: their s/p agree within their combined errors or
   the ranks change the physics.

The project's modules are compiled to bytecode (their __pycache__ folders, which git ignores)
before anything is timed, as an installed package has them: Python writes the bytecode at the
first import, except where PYTHONDONTWRITEBYTECODE is set (as on the machine these benchmarks
ran on), and then every start of `shearband` compiles the modules again, about 0.1 s of CPU.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import ROOT, run_with_page
from dem.cases import plan, write_deck
from dem.process import find_executable
from theory.kit.numfmt import format_pm
from theory.kit.scene import Scene

SMALL = ROOT / "inputs" / "dem-bb-small.toml"
#: The shearband command of this checkout and environment.
SHEARBAND = [sys.executable, "-m", "comparison.cli.main"]
#: `shearband` that prints, at its exit, the CPU time of its own process (its children, LAMMPS
#: and the launcher, not counted): start-up, the watch of the run and the summary.
SHEARBAND_TIMED = [sys.executable, "-c", "import atexit, resource, sys\n"
                   "def cpu():\n    r = resource.getrusage(resource.RUSAGE_SELF)\n"
                   "    print(f'harness process CPU {r.ru_utime + r.ru_stime:.4f}', file=sys.stderr)\n"
                   "atexit.register(cpu)\nsys.argv[0] = 'shearband'\nfrom comparison.cli.main import main\nsys.exit(main())"]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}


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


def write_scene_deck(scene: Scene, folder: Path) -> Path:
    """A fresh folder with the scene's deck, written by `shearband dem deck` (not timed)."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    (folder / "scene.toml").write_text(scene.to_toml())
    r = subprocess.run([*SHEARBAND, "dem", "deck", str(folder / "scene.toml"), "--out", str(folder), "--exact-out"],
                       capture_output=True, text=True, env=ENV)
    if r.returncode:
        raise SystemExit(f"shearband dem deck failed: {r.stderr}")
    return folder


def dem_run(command: list[str], scene_file: Path, folder: Path, np_: int) -> tuple[dict, float, str]:
    """`shearband dem run` (``command``: SHEARBAND or SHEARBAND_TIMED) of ``scene_file`` into
    ``folder`` itself (--exact-out) on ``np_`` ranks, without progress lines: its summary, the
    command's wall time (end to end) and what it wrote to stderr."""
    t0 = time.monotonic()
    r = subprocess.run([*command, "dem", "run", str(scene_file), "--out", str(folder), "--exact-out",
                        "--np", str(np_), "--no-progress"], capture_output=True, text=True, env=ENV)
    e2e = time.monotonic() - t0
    if r.returncode:
        raise SystemExit(f"shearband dem run failed: {r.stderr.strip()[-2000:]}")
    return json.loads((folder / "summary.json").read_text()), e2e, r.stderr


def overhead(scene: Scene, out: Path, repeat: int, np_: int) -> dict:
    """`shearband dem run` against the same deck run by hand (`mpirun -np N lmp -in deck.in` with
    the shear and production times the harness ended up with), both on a folder where
    `shearband dem deck` wrote the deck, interleaved (harness, by hand, harness, ...).  End to
    end is the command's wall time: for the harness its start-up, reading the walls back, the
    handshake and the summary are in it.  Prints each run and the ratios; returns them."""
    runs = []  # (kind, steps, loop s, lammps wall s, end-to-end s)
    waits = []  # (sleeps, control.in reads) of each harness run
    cpu = []
    s0 = None
    label = scene.name
    for k in range(2 * repeat + 1):
        if k % 2 == 0:
            folder = write_scene_deck(scene, out / f"{label}-harness-{k // 2}")
            s, e2e, err = dem_run(SHEARBAND_TIMED, folder / "scene.toml", folder, np_)
            text = (folder / "log.lammps").read_text()
            t, steps, _ = loop_time(text)
            runs.append(("harness", s["steps"], t, s["wall_time_s"], e2e))
            waits.append((len(re.findall(r"^shell sleep", text, re.M)), len(re.findall(r"^include +control.in", text, re.M))))
            whole = float(re.findall(r"harness process CPU (\S+)", err)[-1])
            cpu.append((s["harness_cpu_s"], whole))
            sp = s["stress_ratio"]
            print(f"{label}: harness, {np_} rank(s): s/p = {format_pm(sp['mean'], sp['se'])} (relative "
                  f"{sp['se'] / sp['mean']:.4f}), stop: {s['stop_reason']}, t_steady = {s['t_steady']:.2f}, "
                  f"t_production = {s['t_production']:.2f}, {s['steps']} steps; `shearband dem run` {e2e:.1f} s, "
                  f"LAMMPS {s['wall_time_s']:.1f} s, loop {t:.1f} s; harness CPU {s['harness_cpu_s']:.2f} s while LAMMPS ran, "
                  f"{whole:.2f} s start to exit; "
                  f"load {os.getloadavg()[0]:.2f}", flush=True)
            if s0 is None:
                s0 = s
            elif s["steps"] != s0["steps"] or s["stress_ratio"] != s0["stress_ratio"]:
                print("WARNING: two harness runs of the scene differ (the handshake should make them identical)")
        else:
            folder = write_scene_deck(scene, out / f"{label}-hand-{k // 2}")
            t_shear = s0["t_steady"] - s0["t_shear_begin"]
            wall, log = by_hand(folder, np_, t_shear=f"{t_shear - 0.5:.6f}", t_prod=f"{s0['t_production'] - 0.5:.6f}")
            steps = int(re.findall(r"SHEARBAND done step (\d+)", log)[-1])
            t, _, _ = loop_time(log)
            runs.append(("by hand", steps, t, wall, wall))
            print(f"{label}: by hand, {np_} rank(s): {steps} steps{'' if steps == s0['steps'] else ' (NOT the harness steps)'}; "
                  f"LAMMPS {wall:.1f} s, loop {t:.1f} s; load {os.getloadavg()[0]:.2f}", flush=True)
    kinds = [r[0] for r in runs]
    print(f"{label}: harness overhead per time step ({repeat + 1} harness and {repeat} by-hand runs, interleaved; "
          "ratio of the medians, range of neighbouring pairs):")
    result = {}
    for name, col in (("LAMMPS loop time", 2), ("LAMMPS wall time", 3), ("end to end", 4)):
        per = [r[col] / r[1] for r in runs]
        h = statistics.median(v for v, kd in zip(per, kinds) if kd == "harness")
        b = statistics.median(v for v, kd in zip(per, kinds) if kd == "by hand")
        rs = _ratios(kinds, per)
        hf = min(v for v, kd in zip(per, kinds) if kd == "harness")
        bf = min(v for v, kd in zip(per, kinds) if kd == "by hand")
        result[name] = (h / b - 1, hf / bf - 1)
        print(f"  {name:17s}: harness {1e6 * h:.1f} us/step, by hand {1e6 * b:.1f} us/step: {100 * (h / b - 1):+.2f} % "
              f"(pairs {100 * (min(rs) - 1):+.2f} .. {100 * (max(rs) - 1):+.2f} %); fastest of each {1e6 * hf:.1f} and "
              f"{1e6 * bf:.1f} us/step: {100 * (hf / bf - 1):+.2f} %")
    print(f"  handshake: LAMMPS slept {', '.join(str(w) for w, _ in waits)} times at "
          f"{', '.join(str(n) for _, n in waits)} segment boundaries (0.001 s + a fork each; the harness had "
          "answered before LAMMPS first looked at all the others); harness CPU while LAMMPS ran "
          f"{', '.join(f'{c:.2f}' for c, _ in cpu)} s, start to exit {', '.join(f'{w:.2f}' for _, w in cpu)} s "
          f"(median {statistics.median(w for _, w in cpu):.2f} s; each second of it takes a core from the ranks)")
    hand_wall = statistics.median(r[3] for r in runs if r[0] == "by hand")
    result["harness CPU share"] = statistics.median(w for _, w in cpu) / hand_wall
    print(f"  the harness's CPU from start to exit over the by-hand LAMMPS wall time (medians): "
          f"{100 * result['harness CPU share']:.2f} %")
    return result


def probe_scene() -> Scene:
    """About 300 spheres and 306 000 steps (12 to 25 s of LAMMPS on 2 idle ranks, by machine):
    BB, H = 8, U = 1, 36 d^2, 75 time units of production."""
    return Scene.from_mapping({"name": "probe-bb-h8", "case": "BB", "U": 1.0, "H": 8.0, "psi": "pi/4",
                               "dem": {"wall_area": 36.0, "max_time": 75.0}})


VALIDATE = ROOT / "inputs" / "validate-bb-small.toml"


def verdict(out: Path, ranks=(1, 2)) -> dict:
    """The main job's scene run to its verdict from scratch on each number of ranks: particle-steps,
    wall time, s/p and its error; prints a table and returns its rows by ranks."""
    rows = {}
    for np_ in ranks:
        folder = out / f"verdict-np{np_}"
        shutil.rmtree(folder, ignore_errors=True)
        s, e2e, _ = dem_run(SHEARBAND, VALIDATE, folder, np_)
        _, _, work = loop_time((folder / "log.lammps").read_text())
        rows[np_] = {"steps": s["steps"], "particle_steps": work, "wall": e2e, "lammps": s["wall_time_s"],
                     "sp": s["stress_ratio"], "stop": s["stop_reason"], "t_production": s["t_production"]}
        print(f"verdict, {np_} rank(s): {s['steps']} steps, {work:.3e} particle-steps, {e2e:.1f} s end to end "
              f"(LAMMPS {s['wall_time_s']:.1f} s); load {os.getloadavg()[0]:.2f}", flush=True)
    print(f"\nThe main job's scene ({VALIDATE.relative_to(ROOT)}) to its verdict, by ranks:\n")
    print("| ranks | s/p | relative s.e. | se_reliable | stop | production | steps | particle-steps | wall s | LAMMPS s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for np_, w in rows.items():
        sp = w["sp"]
        print(f"| {np_} | {format_pm(sp['mean'], sp['se'])} | {sp['se'] / sp['mean']:.4f} | {sp.get('se_reliable')} | "
              f"{w['stop']} | t = {w['t_production']:.0f} | {w['steps']} | {w['particle_steps']:.3e} | {w['wall']:.1f} | "
              f"{w['lammps']:.1f} |")
    if len(rows) == 2:
        (a, wa), (b, wb) = rows.items()
        z = (wb["sp"]["mean"] - wa["sp"]["mean"]) / (wa["sp"]["se"] ** 2 + wb["sp"]["se"] ** 2) ** 0.5
        print(f"\n{b} ranks against {a}: wall time x {wb['wall'] / wa['wall']:.2f}, particle-steps x "
              f"{wb['particle_steps'] / wa['particle_steps']:.2f}, s/p apart by z = {z:+.2f} combined standard errors; "
              f"time per particle-step x {(wb['wall'] / wb['particle_steps']) / (wa['wall'] / wa['particle_steps']):.2f}")
    return rows


def compile_project() -> None:
    """The project's modules compiled to bytecode, as an installed package has them (see above)."""
    for package in ("theory", "dem", "comparison"):
        if not compileall.compile_dir(ROOT / package, quiet=1):
            raise SystemExit(f"bench_dem.py: compiling {package} to bytecode failed")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench"))
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="by-hand/harness pairs after the first harness run (default 3)")
    ap.add_argument("--np", dest="np_", type=int, default=2, help="MPI ranks of every run (default 2)")
    ap.add_argument("--only", choices=("small", "probe", "verdict"),
                    help="measure the overhead on one of the two scenes only, or only the verdict by ranks")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        raise SystemExit("bench_dem.py: --repeat must be at least 1")
    out = Path(args.out)
    scene = Scene.load(SMALL)
    compile_project()
    print(f"load average at start: {os.getloadavg()}; the project's modules compiled to bytecode "
          f"(PYTHONDONTWRITEBYTECODE {'set' if os.environ.get('PYTHONDONTWRITEBYTECODE') else 'not set'})")
    if not args.skip_throughput:
        for np_ in (1, 2):
            folder = fresh(out / f"throughput-np{np_}", scene)
            wall, log = by_hand(folder, np_, t_prep=20, t_shear=5, t_prod=0)
            t, steps, work = loop_time(log, "shear")
            print(f"throughput, {np_} rank(s): {work / t:.3e} particle-steps/s  ({steps} shear steps; whole run {wall:.1f} s)")
    results = {}
    for name, sc in (("small", scene), ("probe", probe_scene())):
        if args.only and args.only != name:
            continue
        t0 = time.monotonic()
        plan(sc)
        print(f"{sc.name}: planning the deck (wall arrays by Monte Carlo; `shearband dem deck` does it, `dem run` "
              f"on the deck it wrote reads the walls back): {time.monotonic() - t0:.2f} s")
        results[sc.name] = overhead(sc, out, args.repeat, args.np_)
    if args.only in (None, "verdict"):
        verdict(out)
    if results:
        print("harness overhead end to end (target < 3 %; medians, fastest against fastest): "
              + ", ".join(f"{n} {100 * r['end to end'][0]:+.2f} %, {100 * r['end to end'][1]:+.2f} %"
                          for n, r in results.items())
              + "; the harness's CPU over the by-hand wall time: "
              + ", ".join(f"{n} {100 * r['harness CPU share']:.2f} %" for n, r in results.items()))
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    run_with_page("bench-dem", "DEM: particle-steps and wall time to the s/p verdict", main)
