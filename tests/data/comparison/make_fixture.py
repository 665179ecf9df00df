"""Re-make the short real run in tests/data/comparison/run/ from deck.in (provenance).

    cd tests/data/comparison && .venv/bin/python make_fixture.py

Runs ``mpirun -np 2 lmp -in deck.in`` (200 000 steps of shear to a steady state, then 200
dumped steps), gzips the dumps, and writes scene.toml and a summary.json in the layout of
dem/RUNFOLDER.md, with the wall forces averaged from walls.dat.
"""

import gzip
import json
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
VARS = {"U": 2.0, "nequil": 200000, "nprod": 200, "every": 20, "dt": 3.0e-4}
L, SPACING, N_FLOW = 6.0, 1.2, 200

SCENE = """# The short run of deck.in: two bumpy walls of glued spheres at spacing l = 0.2 d
# (sin psi = (d + l)/(2 d) = 0.6), 200 flowing spheres on 36 d^2.
name = "fixture-bb"
case = "BB"
U = {U}
H = {H!r}
psi = {psi!r}
e = 0.7
mu = 0.5

[dem]
wall_area = {area}
stiffness = 10000.0
wall_layout = "regular"
stresses = true
"""


def make_run(RUN: Path, bindir: Path | None = None, gz: bool = True, **overrides) -> Path:
    """Run deck.in with ``VARS`` (updated by ``overrides``) and lay out a run folder at ``RUN``."""
    lmp = Path(bindir) if bindir else Path(sys.executable).parent
    run_vars = {**VARS, **overrides}
    RUN = Path(RUN)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(lmp / "mpirun"), "-np", "2", str(lmp / "lmp"), "-in", str(HERE / "deck.in"), "-log", "log.lammps"]
        for k, v in run_vars.items():
            cmd += ["-var", k, str(v)]
        subprocess.run(cmd, cwd=tmp, check=True, stdout=subprocess.DEVNULL)
        RUN.mkdir(parents=True, exist_ok=True)
        for name in ("production.dump", "contacts.dump"):
            if gz:
                with open(Path(tmp) / name, "rb") as src, gzip.open(RUN / (name + ".gz"), "wb", compresslevel=9) as dst:
                    shutil.copyfileobj(src, dst)
            else:
                shutil.copy(Path(tmp) / name, RUN / name)
        for name in ("walls.dat", "chunks.dat"):
            shutil.copy(Path(tmp) / name, RUN / name)
    write_summary(RUN, run_vars, gz)
    return RUN


def write_summary(RUN: Path, run_vars: dict, gz: bool = True) -> None:
    """scene.toml and summary.json in the layout dem writes (dem/bb/summary.py)."""
    (RUN / "scene.toml").write_text(SCENE.format(U=float(run_vars["U"]), H=N_FLOW / L**2,
                                                 psi=math.asin(SPACING / 2), area=L * L))
    w = np.loadtxt(RUN / "walls.dat")
    step, t, gap, fxt, fyt, fxb, fyb = w.T
    area = L * L
    from comparison.measure.reader import LammpsDump

    fr = next(iter(LammpsDump(RUN / ("production.dump" + (".gz" if gz else "")))))
    y, types = fr.pos[:, 1], fr.types
    summary = {
        "complete": True,
        "note": "written by tests/data/comparison/make_fixture.py, not by dem; frames are instantaneous",
        "stress_ratio": {"mean": float(np.mean(-fxt / fyt)), "se": float(np.std(-fxt / fyt, ddof=1) / math.sqrt(len(t)))},
        "pressure_measured": {"top": {"mean": float(np.mean(fyt) / area)},
                              "bottom": {"mean": float(-np.mean(fyb) / area)}, "imposed": 1.0},
        "gap": {"mean": float(gap.mean()), "se": float(gap.std(ddof=1) / math.sqrt(len(gap))),
                "definition": "y_wall_top - y_wall_bottom: distance between the centre planes of the walls' spheres",
                "y_wall_bottom": float(y[types == 2].mean()), "y_wall_top": float(y[types == 3].mean())},
        "t_steady": float(t[0]),
        "n_flow": N_FLOW,
        "wall_area": area,
        "dt": run_vars["dt"],
        "timestep_between_frames": run_vars["every"],
    }
    (RUN / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def main():
    make_run(HERE / "run")


if __name__ == "__main__":
    main()
