"""Statistics of wall time series: block averages, steady state, and the stopping rule.

Standard error of the mean of a correlated series by blocking (Flyvbjerg & Petersen 1989,
J. Chem. Phys. 91, 461): the series is averaged in pairs again and again; the naive standard
error of the block means grows with the block length until blocks are longer than the
correlation time, then levels off.  We take the largest estimate among the levels that still
have at least ``MIN_BLOCKS`` blocks (conservative: an estimate on the plateau, never one from
blocks shorter than the correlation time).

Blocking alone fails when the series is not much longer than its correlation time: the
longest blocks allowed (n / MIN_BLOCKS samples) are then shorter than the correlation time, the
plateau is never reached, and the estimate is too small.  The gap under a wall free to move at
fixed pressure is such a series (at H = 5, U = 1 its fast correlation time alone is 3-4 time
units, and on productions of 30 blocking gave half the true standard error;
python benchmarks/se_calibration.py, docs/results/se-calibration.md).
:func:`estimate`, which the summary and the stopping rule use, therefore takes the larger of
the blocking estimate and Geyer's initial monotone sequence estimate (Geyer 1992, Statist.
Sci. 7, 473), which sums the autocorrelation function up to where its pair sums stop being
positive and decreasing.  It records the integrated correlation time and the effective number
of samples that go with the error, and whether the blocking curve levelled off; an error
without both (``reliable``) is a lower bound.  No estimate from one series sees correlations
longer than the series: that gap also has some, and its errors stay below the true ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Fewest blocks a blocking level may have to count.
MIN_BLOCKS = 16
#: Steady state: the means of two consecutive windows agree within this many standard errors.
STEADY_SIGMAS = 2.0


#: Fewest effective samples (n / tau) for a standard error to count as reliable.
N_EFF_RELIABLE = 50


@dataclass(frozen=True)
class Estimate:
    mean: float
    se: float
    n: int
    block: int  # samples per block at the chosen level
    tau: float = math.nan  # integrated correlation time in samples: se^2 = var tau / n
    plateau: bool = False  # the blocking estimates levelled off within the series

    @property
    def n_eff(self) -> float:
        """Effective number of independent samples, n / tau."""
        return self.n / self.tau if self.tau > 0 else math.nan

    @property
    def reliable(self) -> bool:
        """Whether the standard error can be trusted: the blocking estimates levelled off, and
        the series holds at least N_EFF_RELIABLE independent samples.  If not, it is a lower
        bound: the series has correlations longer than blocking could see, or too few samples
        for the error estimate itself to be good to better than tens of percent."""
        return bool(self.plateau and self.n_eff >= N_EFF_RELIABLE)

    def as_dict(self) -> dict:
        return {"mean": self.mean, "se": self.se, "n_samples": self.n, "block_samples": self.block,
                "tau_samples": self.tau, "n_eff": self.n_eff, "se_plateau": self.plateau,
                "se_reliable": self.reliable}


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
    levels = [(best_se, n)]
    y, block = x.copy(), 1
    while len(y) >= 2 * MIN_BLOCKS:
        m = len(y) // 2
        y = 0.5 * (y[: 2 * m : 2] + y[1 : 2 * m : 2])
        block *= 2
        se = float(y.std(ddof=1) / math.sqrt(len(y)))
        levels.append((se, len(y)))
        if se > best_se:
            best_se, best_block = se, block
    if n < MIN_BLOCKS:
        best_se = math.inf  # too short to say
    return Estimate(mean, best_se, n, best_block, plateau=_levelled_off(levels))


def _levelled_off(levels: list) -> bool:
    """Whether the blocking curve has levelled off: the estimate of the last level (the longest
    blocks) exceeds the one three levels before (blocks 8 times shorter) by no more than twice
    its own statistical error, se / (2 (m - 1))^(1/2) for m blocks.  For a series with
    correlations longer than the blocks it still rises by 10 to 30 % per doubling."""
    if len(levels) < 4:
        return False
    (se, m), (se_before, _) = levels[-1], levels[-4]
    return bool(se - se_before <= 2.0 * se / math.sqrt(2.0 * (m - 1)))


def autocorrelation(x) -> np.ndarray:
    """Normalised autocorrelation function rho(k), k = 0 .. n-1, of a series (the biased
    estimator, sums over n - k pairs divided by n; by FFT)."""
    # the correlation by numpy's FFT, zero-padded to a power of two >= 2n - 1 (no circular
    # wrap-around); numpy.fft, not scipy.fft: the harness's run does not import scipy for it
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = len(x)
    m = 1 << max(0, (2 * n - 2).bit_length())
    c = np.fft.irfft(np.fft.rfft(x, m) * np.fft.rfft(x[::-1], m), m)[n - 1: 2 * n - 1]
    return c / c[0] if c[0] > 0 else np.zeros_like(c)


def geyer_tau(x) -> float:
    """Integrated correlation time tau = 1 + 2 sum rho(k), in samples, by Geyer's initial
    monotone sequence: the pair sums rho(2m) + rho(2m+1) are summed while they are positive,
    each capped by the one before.  tau < 1 for an anticorrelated series."""
    rho = autocorrelation(x)
    n = len(rho) // 2
    pairs = rho[: 2 * n : 2] + rho[1 : 2 * n : 2]
    stop = np.flatnonzero(pairs <= 0)
    pairs = np.minimum.accumulate(pairs[: stop[0] if len(stop) else n])
    return float(-1.0 + 2.0 * pairs.sum()) if len(pairs) else 1.0


def reached_target(mean: float, se: float, target_se: float) -> bool:
    """The stop rule of production, the same for every case: the standard error of s/p at most
    ``target_se`` times its magnitude."""
    return bool(math.isfinite(se) and se <= target_se * abs(mean))


def estimate(x) -> Estimate:
    """Mean and standard error of a correlated series: the larger of the blocking and the
    initial monotone sequence estimates (see the module docstring), with tau and n_eff."""
    x = np.asarray(x, dtype=float)
    b = blocked_se(x)
    if b.n < MIN_BLOCKS or not math.isfinite(b.se):
        return b
    var = float(x.var())
    if var == 0.0:
        return Estimate(b.mean, 0.0, b.n, b.block, 1.0, True)
    se = max(b.se, math.sqrt(var * max(geyer_tau(x), 0.0) / b.n))
    return Estimate(b.mean, se, b.n, b.block, b.n * se * se / var, b.plateau)


def control_variates(y, controls, known) -> np.ndarray:
    """The series y less its regression on control series of known long-run means:
    ``y - (X - known) beta``, X the controls (one column each), beta the least-squares slope of
    y on X over the same rows.  Its mean estimates y's long-run mean as well (each control's
    own mean converges to ``known``), and the part of y's fluctuations that follows the
    controls, which the long-run mean does not keep, leaves the series; its standard error is
    then that of the remaining fluctuations.  For the walls of a BB run the controls are the two
    wall pressures (the top wall's pinned to p by its servo, the bottom's by the layer's
    momentum balance) and the top wall's velocity (mean zero)."""
    y = np.asarray(y, dtype=float)
    X = np.asarray(controls, dtype=float).reshape(len(y), -1)
    if len(y) <= X.shape[1] + 1:
        return y.copy()
    beta = np.linalg.lstsq(X - X.mean(axis=0), y - y.mean(), rcond=None)[0]
    return y - (X - np.asarray(known, dtype=float)) @ beta


def steady_since(t, series: list, window: float, t0: float) -> float | None:
    """The start time of the first of two consecutive windows (of the given length, after t0)
    whose means agree for every series within ``STEADY_SIGMAS`` combined standard errors;
    None if there is none yet.  Production starts at the end of the second window."""
    return steady_scan(t, series, window, t0)[0]


def steady_scan(t, series: list, window: float, t0: float, start: float | None = None,
                floors: list | None = None) -> tuple[float | None, float]:
    """steady_since, resumable: (the start found or None, the start to try next).  The windows
    tried are t0, t0 + window/2, ...; passing the returned next start back (with more data)
    skips the pairs of windows already complete and rejected, and gives the same answer as a
    scan from t0 (the same sums, in the same order).

    ``floors``, one per series (or None): a function ``floor(a, b)`` of the row masks of the two
    windows giving the least standard error of that series' mean over either window, for a
    series whose correlations are longer than a window (blocking within one window cannot see
    them); the error of each window is the larger of its blocking estimate and the floor."""
    t = np.asarray(t)
    start = t0 if start is None else start
    floors = floors or [None] * len(series)
    if len(t) == 0:
        return None, start
    while start + 2 * window <= t[-1] + 1e-12:
        a = (t > start) & (t <= start + window)
        b = (t > start + window) & (t <= start + 2 * window)
        ok = True
        for x, floor in zip(series, floors):
            x = np.asarray(x)
            ea, eb = blocked_se(x[a]), blocked_se(x[b])
            se_a, se_b = ea.se, eb.se
            if floor is not None:
                f = floor(a, b)
                se_a, se_b = max(se_a, f), max(se_b, f)
            if not (abs(ea.mean - eb.mean) <= STEADY_SIGMAS * math.hypot(se_a, se_b)):
                ok = False
                break
        if ok:
            return start, start
        start += window / 2
    return None, start
