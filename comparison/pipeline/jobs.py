"""How many scenes run at once on this machine: the cores, and ``jobs`` times ``np`` within them."""

from __future__ import annotations

import os

from theory.errors import ParameterError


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
