"""``shearband sweep-dem`` on SS scenes: run each homogeneous-shear scene, gather mu(I) and nu(I).

An SS scene has no theory profile to compare with here (the bulk calibration,
``shearband calibrate``, reads the run folders); the sweep runs the DEM of every scene, ``jobs``
at a time, each into ``ROOT/<name>-<hash>/`` (a finished folder is reused), and gathers one row
per run: I, s/p, nu, T, P_yy with their standard errors and the regime flags, beside the
paper model's s/p and nu at the measured I (``shearband simple-shear --I``), into
``sweep.md`` and ``sweep.json`` in ``--out``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from comparison.pipeline.jobs import run_scenes
from comparison.pipeline.validate import default_out
from dem.cases import run
from dem.runfolder import RunFolder
from theory.kit.errors import ParameterError, ShearbandError
from theory.kit.files import atomic_write, make_folder
from theory.kit.numfmt import format_pm, num
from theory.kit.scene import Scene
from theory.model import Model
from theory.simple_shear import at_inertial

COLUMNS = ("stress_ratio", "volume_fraction", "inertial_number", "temperature", "pressure_measured")


def _worker(scene, folder: str, np_: int) -> dict:
    return run(scene, folder, np=np_, progress=False, exact=True)


def row(name: str, folder, summary: dict) -> dict:
    r = {"name": name, "folder": str(folder), "I_imposed": summary["scene"]["I"], "mu": summary["scene"]["mu"],
         "homogeneous": summary["regime"]["homogeneous_simple_shear"], "banded": summary["regime"]["banded"],
         "strain_production": summary["strain_production"], "stop_reason": summary["stop_reason"],
         "wall_time_s": summary["wall_time_s"]}
    for key in COLUMNS:
        r[key] = summary[key]["mean"]
        r[key + "_se"] = summary[key]["se"]
    r.update(theory_at(summary["scene"], r["inertial_number"]))
    return r


def theory_at(scene: dict, I: float) -> dict:
    """The paper model's homogeneous state at the measured I (``shearband simple-shear --I``)."""

    try:
        st = at_inertial([I], Model(scene["e"], scene["epsilon"], scene["nu_s"]))
        return {"theory_stress_ratio": float(st["stress_ratio"][0]), "theory_volume_fraction": float(st["nu"][0])}
    except (ShearbandError, ValueError):
        return {"theory_stress_ratio": math.nan, "theory_volume_fraction": math.nan}


def render(rows: list[dict]) -> str:
    head = ("| scene | mu | I | s/p | theory s/p | nu | theory nu | T/(p/rho) | P_yy/p | strain | stop | homogeneous |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in sorted(rows, key=lambda r: (r["mu"], r["I_imposed"])):
        lines.append(f"| {r['name']} | {r['mu']:g} | {r['I_imposed']:g} | "
                     f"{format_pm(r['stress_ratio'], r['stress_ratio_se'])} | "
                     f"{num(r['theory_stress_ratio'], '.4f')} | "
                     f"{format_pm(r['volume_fraction'], r['volume_fraction_se'])} | "
                     f"{num(r['theory_volume_fraction'], '.4f')} | "
                     f"{format_pm(r['temperature'], r['temperature_se'])} | "
                     f"{format_pm(r['pressure_measured'], r['pressure_measured_se'])} | "
                     f"{r['strain_production']:.1f} | {r['stop_reason']} | {'yes' if r['homogeneous'] else 'NO'} |")
    return "\n".join(lines) + "\n"


def is_ss_folder(folder) -> bool:
    """Whether a folder is an SS run folder (its scene.toml says case SS)."""

    try:
        return Scene.load(Path(folder) / "scene.toml").case == "SS"
    except ParameterError:
        return False


def gather_ss(dirs, out, *, allow_missing: bool = False) -> dict:
    """The rows of finished SS run folders into sweep.md and sweep.json in ``out``."""

    rows, missing = [], []
    for d in map(Path, dirs):
        rf = RunFolder(d)
        if not rf.complete:
            if not allow_missing:
                raise ParameterError("RUN_DIR", str(d), "is not a finished SS run folder (no valid summary.json)")
            missing.append({"folder": str(d), "error": "unfinished"})
            continue
        rows.append(row(d.name, d, rf.summary))
    return _write(rows, out, missing=missing)


def _write(rows, out, failed=(), missing=()) -> dict:
    out = make_folder(out)
    md = render(rows)
    atomic_write(out / "sweep.md", md)
    atomic_write(out / "sweep.json", json.dumps({"rows": rows, "failed": list(failed), "missing": list(missing)},
                                                indent=2) + "\n")
    return {"rows": rows, "markdown": md, "files": [str(out / "sweep.md"), str(out / "sweep.json")],
            "failed": list(failed), "missing": list(missing)}


def run_ss_sweep(scenes, *, root="out/validate", out="out/sweep", jobs=None, np: int = 1, say=None) -> dict:
    """Run every SS scene (``jobs`` at a time, ``np`` ranks each) and gather the rows."""

    scenes = list(scenes)
    if any(s.case != "SS" for s in scenes):
        raise ParameterError("scenes", [s.name for s in scenes if s.case != "SS"][0],
                             "a sweep is all SS scenes or all BB scenes")
    rows = []

    def said(scene, folder, summary):
        rows.append(row(scene.name, folder, summary))
        return (f"s/p {format_pm(rows[-1]['stress_ratio'], rows[-1]['stress_ratio_se'])}, "
                f"nu {num(rows[-1]['volume_fraction'], '.4f')}")

    dirs = [default_out(s, root) for s in scenes]
    run = run_scenes(_worker, scenes, dirs, jobs=jobs, np=np, on_result=said, say=say, title="SS sweep")
    return {**_write(rows, out, failed=run.failed), "jobs": run.jobs, "wall_time_s": run.seconds}
