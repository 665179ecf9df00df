"""Statistics of wall time series: block averages, steady state, and the stopping rule.

Standard error of the mean of a correlated series by blocking (Flyvbjerg & Petersen 1989,
J. Chem. Phys. 91, 461): the series is averaged in pairs again and again; the naive standard
error of the block means grows with the block length until blocks are longer than the
correlation time, then levels off.  We take the largest estimate among the levels that still
have at least ``MIN_BLOCKS`` blocks (conservative: an estimate on the plateau, never one from
blocks shorter than the correlation time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Fewest blocks a blocking level may have to count.
MIN_BLOCKS = 16
#: Steady state: the means of two consecutive windows agree within this many standard errors.
STEADY_SIGMAS = 2.0


@dataclass(frozen=True)
class Estimate:
    mean: float
    se: float
    n: int
    block: int  # samples per block at the chosen level

    def as_dict(self) -> dict:
        return {"mean": self.mean, "se": self.se, "n_samples": self.n, "block_samples": self.block}


def blocked_se(x) -> Estimate:
    """Mean and standard error of a correlated series (blocking; see the module docstring)."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n == 0:
        return Estimate(math.nan, math.nan, 0, 0)
    mean = float(x.mean())
    if n < 2:
        return Estimate(mean, math.inf, n, 1)
    best_se, best_block = float(x.std(ddof=1) / math.sqrt(n)), 1
    y, block = x.copy(), 1
    while len(y) >= 2 * MIN_BLOCKS:
        m = len(y) // 2
        y = 0.5 * (y[: 2 * m : 2] + y[1 : 2 * m : 2])
        block *= 2
        se = float(y.std(ddof=1) / math.sqrt(len(y)))
        if se > best_se:
            best_se, best_block = se, block
    if n < MIN_BLOCKS:
        best_se = math.inf  # too short to say
    return Estimate(mean, best_se, n, best_block)


def steady_since(t, series: list, window: float, t0: float) -> float | None:
    """The start time of the first of two consecutive windows (of the given length, after t0)
    whose means agree for every series within ``STEADY_SIGMAS`` combined standard errors;
    None if there is none yet.  Production starts at the end of the second window."""
    return steady_scan(t, series, window, t0)[0]


def steady_scan(t, series: list, window: float, t0: float, start: float | None = None) -> tuple[float | None, float]:
    """steady_since, resumable: (the start found or None, the start to try next).  The windows
    tried are t0, t0 + window/2, ...; passing the returned next start back (with more data)
    skips the pairs of windows already complete and rejected, and gives the same answer as a
    scan from t0 (the same sums, in the same order)."""
    t = np.asarray(t)
    start = t0 if start is None else start
    if len(t) == 0:
        return None, start
    while start + 2 * window <= t[-1] + 1e-12:
        a = (t > start) & (t <= start + window)
        b = (t > start + window) & (t <= start + 2 * window)
        ok = True
        for x in series:
            x = np.asarray(x)
            ea, eb = blocked_se(x[a]), blocked_se(x[b])
            if not (abs(ea.mean - eb.mean) <= STEADY_SIGMAS * math.hypot(ea.se, eb.se)):
                ok = False
                break
        if ok:
            return start, start
        start += window / 2
    return None, start
