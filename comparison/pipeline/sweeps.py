"""Sweeps: validate a set of scenes, several at a time within the cores, and gather them.

:func:`run_sweep` runs :func:`comparison.pipeline.validate.validate` for each scene in a pool of
``jobs`` worker processes (each DEM run takes ``np`` MPI ranks; ``jobs * np`` may not exceed the
cores), then :func:`gather` reads the report folders back into one table (``sweep.md``,
``sweep.json``) and one figure (``sweep.png``): s/p and the thickness against U, DEM beside the
theory's curves for each distinct material, bumpiness and hold-up (:mod:`.gather`).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import sys
import time

from theory.errors import ParameterError
from theory.numfmt import num

from .jobs import cores, plan_jobs  # noqa: F401 - plan_jobs is part of this module's interface
from theory.scene import Scene



#: Seconds between the progress lines of each scene's DEM run in a sweep.
PROGRESS_EVERY = 30.0


def _worker(scene: Scene, out: str, np: int) -> dict:
    from . import validate as V
    from .progress import RunMonitor

    label = scene.name or scene.case

    def say(line):
        print(f"{label}: {line.strip()}", file=sys.stderr, flush=True)

    RunMonitor.EVERY = PROGRESS_EVERY   # this worker process's own copy
    res = V.validate(scene, out, np=np, progress=True, say=say)
    return res.row()


def run_sweep(scenes, *, root="out/validate", out="out/sweep", jobs=None, np: int = 1, say=None) -> dict:
    """Validate every scene (``jobs`` at a time, ``np`` ranks each), then :func:`gather` them."""
    from .gather import gather
    from .validate import default_out

    scenes = list(scenes)
    if not scenes:
        raise ParameterError("scenes", None, "give at least one scene")
    if any(s.case == "SS" for s in scenes):
        from .ss_sweep import run_ss_sweep

        return run_ss_sweep(scenes, root=root, out=out, jobs=jobs, np=np, say=say)
    seen = {}
    for s in scenes:
        if s.hash in seen:
            raise ParameterError("scenes", s.name, f"is the same scene as {seen[s.hash]} (same hash)")
        seen[s.hash] = s.name
        if s.dem is None or s.case != "BB":
            raise ParameterError("scene", s.name, "needs a [dem] table and case BB (the DEM runs BB only)")
    n = plan_jobs(len(scenes), jobs, np)
    if say is None:
        def say(line):
            print(line, file=sys.stderr, flush=True)
    dirs = [default_out(s, root) for s in scenes]
    say(f"sweep of {len(scenes)} scenes, {n} at a time, {np} MPI rank(s) each")
    failed = []
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        futures = {pool.submit(_worker, s, str(d), np): (s, d) for s, d in zip(scenes, dirs)}
        done = 0
        for fut in cf.as_completed(futures):
            s, d = futures[fut]
            done += 1
            try:
                row = fut.result()
                say(f"[{done}/{len(scenes)}] {s.name}: s/p DEM {num(row['dem_stress_ratio'], '.4f')}, theory "
                    f"{num(row['theory_stress_ratio'], '.4f')} ({time.perf_counter() - t0:.0f} s)")
            except Exception as exc:  # noqa: BLE001 - one failed scene does not stop the others
                failed.append({"name": s.name, "folder": str(d), "error": f"{type(exc).__name__}: {exc}".splitlines()[0]})
                say(f"[{done}/{len(scenes)}] {s.name}: FAILED: {failed[-1]['error']}")
    ok_dirs = [d for d in dirs if str(d) not in {f["folder"] for f in failed}]
    res = gather(ok_dirs, out) if ok_dirs else {"rows": [], "markdown": "", "files": []}
    res["failed"] = failed
    res["jobs"] = n
    return res
