"""How many scenes run at once on this machine (the cores, and ``jobs`` times ``np`` within
them), and the pool that runs them: :func:`run_scenes`, the one of the BB and the SS sweeps."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import sys
import time
from dataclasses import dataclass, field

from theory.kit.errors import ParameterError


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def plan_jobs(n_scenes: int, jobs: int | None, np: int, n_cores: int | None = None) -> int:
    """How many scenes run at once: ``jobs``, or as many as the cores hold at ``np`` ranks each."""
    n_cores = cores() if n_cores is None else n_cores
    if isinstance(np, bool) or not isinstance(np, int) or np < 1:
        raise ParameterError("--np", np, "must be a positive integer (MPI ranks per scene)")
    if np > n_cores:
        raise ParameterError("--np", np, f"exceeds the {n_cores} cores of this machine (use `shearband slurm` for more)")
    if jobs is None:
        jobs = max(1, n_cores // np)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError("--jobs", jobs, "must be a positive integer")
    if jobs * np > n_cores:
        raise ParameterError("--jobs", jobs, f"times --np {np} exceeds the {n_cores} cores of this machine")
    return min(jobs, max(1, n_scenes))


def say_stderr(line: str) -> None:
    """A sweep's progress line, on stderr (the default ``say``)."""
    print(line, file=sys.stderr, flush=True)


@dataclass
class PoolRun:
    """What :func:`run_scenes` did: ``jobs`` at a time, the ``failed`` scenes ({name, folder,
    error}) and the wall time in seconds."""

    jobs: int
    failed: list = field(default_factory=list)
    seconds: float = 0.0


def run_scenes(worker, scenes, dirs, *, jobs, np: int, on_result, say=None, title: str = "sweep") -> PoolRun:
    """Run ``worker(scene, str(folder), np)`` for each scene and its folder in ``dirs``, ``jobs``
    at a time (:func:`plan_jobs`) in spawned worker processes.

    As each finishes, ``on_result(scene, folder, result)`` returns what its progress line says
    (the line adds ``[done/total] name:`` before and the seconds since the start after).  A
    scene whose worker or ``on_result`` raises is a failure, said and kept in
    :attr:`PoolRun.failed`: one failed scene does not stop the others.
    """
    n = plan_jobs(len(scenes), jobs, np)
    say = say or say_stderr
    say(f"{title} of {len(scenes)} scenes, {n} at a time, {np} MPI rank(s) each")
    run = PoolRun(n)
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        futures = {pool.submit(worker, s, str(d), np): (s, d) for s, d in zip(scenes, dirs)}
        for done, fut in enumerate(cf.as_completed(futures), 1):
            s, d = futures[fut]
            try:
                line = on_result(s, d, fut.result())
                say(f"[{done}/{len(scenes)}] {s.name}: {line} ({time.perf_counter() - t0:.0f} s)")
            except Exception as exc:  # noqa: BLE001 - one failed scene does not stop the others
                run.failed.append({"name": s.name, "folder": str(d),
                                   "error": f"{type(exc).__name__}: {exc}".splitlines()[0]})
                say(f"[{done}/{len(scenes)}] {s.name}: FAILED: {run.failed[-1]['error']}")
    run.seconds = time.perf_counter() - t0
    return run
