"""Timing shared by the benchmark scripts."""

from __future__ import annotations

import math
import time


def best_cpu_time(fn, repeat: int):
    """Best CPU time of this process (time.process_time: robust on a loaded machine) of
    ``repeat`` calls of ``fn``, and the last call's result: ``(seconds, result)``."""
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return best, out
