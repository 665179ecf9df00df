"""Sweeps: validate a set of scenes, several at a time within the cores, and gather them.

:func:`run_sweep` runs :func:`comparison.pipeline.validate.validate` for each scene in a pool of
``jobs`` worker processes (each DEM run takes ``np`` MPI ranks; ``jobs * np`` may not exceed the
cores), then :func:`gather` reads the report folders back into one table (``sweep.md``,
``sweep.json``) and one figure (``sweep.png``): s/p and the thickness against U, DEM beside the
theory's curves for each distinct material, bumpiness and hold-up (:mod:`.gather`).
"""

from __future__ import annotations

import sys

from comparison.pipeline import validate as V
from comparison.pipeline.gather import gather
from comparison.pipeline.jobs import cores, plan_jobs, run_scenes  # noqa: F401 - plan_jobs is part of this module's interface
from comparison.pipeline.ss_sweep import run_ss_sweep
from comparison.pipeline.validate import default_out
from theory.kit.errors import ParameterError
from theory.kit.numfmt import num
from theory.kit.scene import Scene


def _worker(scene: Scene, out: str, np: int) -> dict:
    label = scene.name or scene.case

    def say(line):
        print(f"{label}: {line.strip()}", file=sys.stderr, flush=True)

    res = V.validate(scene, out, np=np, progress=True, say=say)
    return res.row()


def run_sweep(scenes, *, root="out/validate", out="out/sweep", jobs=None, np: int = 1, say=None) -> dict:
    """Validate every scene (``jobs`` at a time, ``np`` ranks each), then :func:`gather` them."""

    scenes = list(scenes)
    if not scenes:
        raise ParameterError("scenes", None, "give at least one scene")
    if any(s.case == "SS" for s in scenes):
        return run_ss_sweep(scenes, root=root, out=out, jobs=jobs, np=np, say=say)
    seen = {}
    for s in scenes:
        if s.hash in seen:
            raise ParameterError("scenes", s.name, f"is the same scene as {seen[s.hash]} (same hash)")
        seen[s.hash] = s.name
        if s.dem is None or s.case != "BB":
            raise ParameterError("scene", s.name, "needs a [dem] table and case BB (sweep-dem runs validate's chain)")
    dirs = [default_out(s, root) for s in scenes]

    def said(scene, folder, row):
        return f"s/p DEM {num(row['dem_stress_ratio'], '.4f')}, theory {num(row['theory_stress_ratio'], '.4f')}"

    run = run_scenes(_worker, scenes, dirs, jobs=jobs, np=np, on_result=said, say=say)
    failed = {f["folder"] for f in run.failed}
    ok_dirs = [d for d in dirs if str(d) not in failed]
    res = gather(ok_dirs, out) if ok_dirs else {"rows": [], "markdown": "", "files": []}
    res["failed"] = run.failed
    res["jobs"] = run.jobs
    return res
