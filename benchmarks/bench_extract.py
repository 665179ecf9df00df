"""Speed of extraction: particle-frames per second, and analysis time against run time.

    .venv/bin/python benchmarks/bench_extract.py                 # synthetic dump, both readers
    .venv/bin/python benchmarks/bench_extract.py --lammps        # also a real run of deck.in
    .venv/bin/python benchmarks/bench_extract.py --run RUN_DIR   # a dem run folder: vs its wall time

Synthetic: a dump of --atoms spheres and --frames frames in the run-folder format, with a
contact dump of ~3 contacts per sphere; the whole extraction (reading, binning, contact
stress, block sums) is timed.  --lammps runs tests/data/comparison/deck.in (250 atoms) for
--nprod production steps dumped every --every steps, and sets the extraction time against
LAMMPS's own loop time of the production run (the target: under 5 percent).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, run_with_page
from comparison.measure.extract import Extraction

sys.path.insert(0, str(ROOT / "tests"))      # the tests' dump writer (tests/ is no package)
from synthetic import write_contacts, write_dump  # noqa: E402


def synthetic(folder: Path, atoms: int, frames: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    L = (atoms / 10.0) ** 0.5                       # hold-up ~ 10 per unit area, gap ~ 20
    hi = (L, 22.0, L)
    fr, cf = [], []
    n_c = 3 * atoms
    for k in range(frames):
        pos = np.column_stack([rng.uniform(0, L, atoms), rng.uniform(1, 21, atoms), rng.uniform(0, L, atoms)])
        vel = np.column_stack([pos[:, 1] / 20, np.zeros(atoms), np.zeros(atoms)]) + rng.normal(0, 0.1, (atoms, 3))
        fr.append({"step": 1000 * k, "pos": pos, "vel": vel, "types": 1})
        # contacts between neighbours in height (branch vectors about a diameter long in y)
        order = np.argsort(pos[:, 1]) + 1
        i = np.concatenate([order[:-s] for s in (1, 2, 3)])[:n_c]
        j = np.concatenate([order[s:] for s in (1, 2, 3)])[:n_c]
        rows = np.column_stack([i, j, rng.normal(size=(len(i), 3))])
        cf.append({"step": 1000 * k, "rows": rows})
    write_dump(folder / "production.dump", fr, hi=hi)
    write_contacts(folder / "contacts.dump", cf, hi=hi)
    return folder / "production.dump", folder / "contacts.dump"


def time_extraction(dump, contacts, reader, dt=None):
    ex = Extraction(dump, contacts=contacts, bin_width=0.25, reader=reader, dt=dt, block_frames=10)
    ex.run()
    return ex.timing


def lammps_run(folder: Path, nprod: int, every: int):
    bindir = Path(sys.executable).parent
    cmd = [str(bindir / "mpirun"), "-np", "2", str(bindir / "lmp"), "-in", str(ROOT / "tests/data/comparison/deck.in"),
           "-var", "nequil", "20000", "-var", "nprod", str(nprod), "-var", "every", str(every), "-log", "log.lammps"]
    subprocess.run(cmd, cwd=folder, check=True, stdout=subprocess.DEVNULL)
    loops = re.findall(r"Loop time of ([0-9.eE+-]+)", (folder / "log.lammps").read_text())
    return float(loops[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--atoms", type=int, default=2000)
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--lammps", action="store_true", help="also time a real run of deck.in")
    ap.add_argument("--nprod", type=int, default=50000)
    ap.add_argument("--every", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--run", nargs="*", default=[], help="dem run folders: extraction time against summary wall_time_s")
    args = ap.parse_args(argv)
    from comparison.measure.reader import _tapped_reader_class

    _tapped_reader_class()          # import MDAnalysis once, outside the timings
    for run in args.run:
        import json

        from comparison.measure.extract import extract_run

        wall = json.loads((Path(run) / "summary.json").read_text()).get("wall_time_s")
        for reader in ("mdanalysis", "numpy"):
            t0 = time.perf_counter()
            prof = extract_run(run, reader=reader)
            el = time.perf_counter() - t0
            pf = prof.n_frames * int(prof.sphere_volume() / (np.pi / 6) + 0.5)
            print(f"run {run}: {prof.n_frames} frames, {pf} particle-frames; extraction ({reader}) {el:.2f} s = "
                  f"{pf / el:.3g} particle-frames/s; the run took {wall:.1f} s: analysis = {100 * el / wall:.2f} %")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dump, contacts = synthetic(tmp, args.atoms, args.frames)
        print(f"synthetic: {args.atoms} atoms x {args.frames} frames, {3 * args.atoms} contacts per frame")
        for reader in ("mdanalysis", "numpy"):
            t = time_extraction(dump, contacts, reader)
            print(f"  reader {reader:10s}: {t['particle_frames']} particle-frames in {t['seconds']:.2f} s = "
                  f"{t['particle_frames_per_second']:.3g} particle-frames/s")
        if args.lammps:
            for every in args.every:
                run = tmp / f"run{every}"
                run.mkdir()
                loop = lammps_run(run, args.nprod, every)
                for reader in ("mdanalysis", "numpy"):
                    t = time_extraction(run / "production.dump", run / "contacts.dump", reader, dt=3e-4)
                    print(f"lammps deck.in, {args.nprod} steps dumped every {every}: run {loop:.2f} s; "
                          f"extraction ({reader}) {t['seconds']:.2f} s = {100 * t['seconds'] / loop:.1f} % of the run, "
                          f"{t['particle_frames_per_second']:.3g} particle-frames/s")


if __name__ == "__main__":
    run_with_page("bench-extract", "Extraction of profiles from dumps: speed", main)
