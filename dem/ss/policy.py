"""Case SS (homogeneous simple shear): its control policy (its summary is dem/ss/summary.py).

The same handshake as BB (:mod:`dem.runner`): at the end of every segment the deck waits for
``control.in`` stamped with that segment's step, and the harness decides from the ss.dat and
diag.dat rows up to that step only, so a run is deterministic whatever the timing.  Shear
ends when two consecutive windows of WINDOW_STRAIN strain agree in s/p and nu (dem.stats) and
the mean P_yy over them is p within their error (the height controller has settled); the error
of nu's window mean is at least the controller's wander (:func:`nu_wander_se`);
production stops when the standard error of s/p is at most target_se of it (after at least
MIN_PROD_WINDOWS windows and MIN_PROD_ROWS rows), or at max_strain / max_time.

s/p is the ratio of the means, -<P_xy>/<P_yy>; its standard error is that of the mean of the
linearised series (-P_xy - R P_yy)/<P_yy> (delta method), by :func:`dem.stats.estimate`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import ClassVar

import numpy as np

from dem import stats
from dem.control import ControlPolicy, boundary_decision
from dem.runfolder import TableTail, read_table
from dem.ss import deck as deckmod

#: Steady-state windows, in strain (and at least T_WINDOW_MIN time units).
WINDOW_STRAIN = 0.5
T_WINDOW_MIN = 2.0
#: Longest shear phase before production starts anyway, in strain.
S_SHEAR_MAX = 10.0
#: The least standard error of nu's mean over a window of strain W, in units of
#: nu GAIN W se(P_yy)/p, se(P_yy) that of P_yy's mean over the later window of the pair
#: (:func:`nu_wander_se`).  1/sqrt(3) for a P_yy noise shorter than the window; measured 0.8 by
#: python benchmarks/ss_steady.py on the finished SS runs (runs/ssset, runs/ss;
#: docs/results/ss-steady.md): over the 658 pairs of windows of their steady parts (from their
#: production starts on) it gives the differences of nu rms 0.92 of their errors and 5 % of them
#: beyond STEADY_SIGMAS = 2 (4.6 % for a normal law), against rms 7.4 and 79 % with the
#: blocking errors alone.
NU_WANDER = 0.8
#: What LAMMPS writes in an SS run folder: tables (rows appended) and dumps.
TABLES = ("ss.dat", "diag.dat", "press.dat")
DUMPS = ("production.dump", "contacts.dump")


def window(p: deckmod.SSPlan) -> float:
    return max(T_WINDOW_MIN, WINDOW_STRAIN / p.gamma_dot)


def series(folder: Path) -> dict:
    """The ss.dat rows as arrays, by column."""
    a = read_table(folder / "ss.dat", deckmod.SS_COLUMNS)
    return {c: a[:, k] for k, c in enumerate(deckmod.SS_COLUMNS)}


def ratio_estimate(num, den) -> dict:
    """mean(num)/mean(den) with the standard error of the linearised series (delta method)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    if len(num) == 0:
        return stats.Estimate(math.nan, math.nan, 0, 0).as_dict()
    r = float(num.mean() / den.mean())
    est = stats.estimate(r + (num - r * den) / den.mean())
    return {**est.as_dict(), "mean": r, "definition": "ratio of the means; error by the delta method"}


def nu_at_steps(d: np.ndarray, steps) -> np.ndarray:
    """diag.dat's volume fraction at the given steps (nan where it has no row), d its rows."""
    steps = np.asarray(steps, float)
    out = np.full(len(steps), math.nan)
    if len(d):  # the last row of a step (a resumed run writes its first step again)
        k = np.searchsorted(d[:, 0], steps, side="right") - 1
        ok = k >= 0
        ok[ok] = d[k[ok], 0] == steps[ok]
        out[ok] = d[k[ok], 3]
    return out


def nu_wander_se(nu, pyy, strain: float, wander: float = NU_WANDER) -> float:
    """The least standard error of the mean of nu over a window of `strain`, from the rows nu
    and pyy of a window: the height controller's wander, wander nu GAIN strain se(P_yy)/p.

    nu is N V_sphere/(L_x L_y L_z) with only L_y free, and d ln L_y/d gamma = GAIN (P_yy - p)/p:
    the difference of the means of ln nu over two consecutive windows is GAIN times the
    integral of (P_yy - p)/p under a triangle of height 1 over both, of standard deviation
    GAIN W (2/3)^(1/2) se(P_yy)/p for a P_yy noise correlated over less than W, that of two
    windows of error nu GAIN W se(P_yy)/(3^(1/2) p) each.  nu's own series, correlated over a
    strain of order 1/GAIN, hides it from blocking within a window.  The policy passes the
    later window of a pair: in a transient P_yy drifts most in the earlier one, and a drift
    taken for noise would widen the error that has to catch it."""
    if len(nu) == 0:
        return 0.0
    se = stats.estimate(pyy).se
    return float(wander * deckmod.GAIN * strain * np.mean(nu) * se) if math.isfinite(se) else 0.0


def decide(ss: dict, nu: np.ndarray, step: int, phase: str, first: dict, win: float, p, steady: int, stop: int,
           scan_from, wander: float = NU_WANDER) -> dict:
    """The SS decision at the segment boundary `step` (:func:`dem.control.boundary_decision`):
    steady when two consecutive windows agree in s/p and nu and the mean P_yy over them is p
    within their error; the error of s/p that of the ratio of the means; that of nu at least
    the controller's wander (:func:`nu_wander_se` with `wander`; 0 leaves the blocking error
    alone)."""
    ss = ss if "t" in ss else {**ss, "t": ss["time"]}

    def steady_start(m, t, t0, scan_from):
        ok = np.isfinite(nu[m])
        sp = -ss["Pxy"][m] / ss["Pyy"][m]
        nu_ok, pyy_ok = nu[m][ok], ss["Pyy"][m][ok]
        strain = win * p.gamma_dot

        def nu_floor(a, b):  # the P_yy noise of the later window (nu_wander_se)
            return nu_wander_se(nu_ok[b], pyy_ok[b], strain, wander)

        start, scan_from = stats.steady_scan(t[ok], [sp[ok], nu_ok], win, t0, scan_from,
                                             floors=[None, nu_floor if wander > 0 else None])
        if start is not None and not pressure_settled(t, ss["Pyy"][m], start, win):
            return None, start + win / 2  # the windows agree but the box still moves: look further on
        return start, scan_from

    def production(m, mp):
        est = ratio_estimate(-ss["Pxy"][m][mp], ss["Pyy"][m][mp])
        return est["mean"], est["se"], est["n_samples"]

    return boundary_decision(ss, step, phase, first, win, p.dem, steady, stop, scan_from, steady_start, production)


def pressure_settled(t, pyy, start: float, win: float) -> bool:
    """Whether the mean P_yy over the two windows from `start` is p = 1 within STEADY_SIGMAS
    standard errors: the integral controller has done its work (while the box still compacts
    or dilates, <P_yy> stays off p by the drift of ln L_y over GAIN strains, and s/p and nu may
    agree between two windows within their noise all the same)."""
    m = (t > start) & (t <= start + 2 * win)
    est = stats.estimate(pyy[m])
    return bool(math.isfinite(est.se) and abs(est.mean - 1.0) <= stats.STEADY_SIGMAS * est.se)


class SimpleShearPolicy(ControlPolicy):
    """Homogeneous simple shear (SS): watches ss.dat (the stress tensor) and, beside it,
    diag.dat's volume fraction; decides by :func:`decide`.  Progress in strain."""

    table = "ss.dat"
    columns = deckmod.SS_COLUMNS
    lammps_vars: ClassVar[dict] = {"s_shear": repr(S_SHEAR_MAX)}
    unit = "strain"

    def __init__(self, scene, plan, folder):
        super().__init__(scene, plan, folder)
        self.window = window(plan)
        self.scan_from = None  # where the steady-state scan goes on (only saves work)
        self._diag = TableTail(Path(folder) / "diag.dat", deckmod.DIAG_COLUMNS)

    @property
    def horizon(self) -> float:
        return S_SHEAR_MAX + self.plan.max_time * self.plan.gamma_dot

    def in_units(self, t: float) -> float:
        return max(0.0, (t - self.plan.t_prep) * self.plan.gamma_dot)

    def close(self) -> None:
        self._diag.close()

    def series(self, rows: np.ndarray) -> dict:
        ss = {c: rows[:, k] for k, c in enumerate(self.columns)}
        ss["t"] = ss["time"]
        ss["nu"] = nu_at_steps(self._diag.update(), ss["step"])
        return ss

    def decide(self, ser: dict, step: int, phase: str, first: dict, steady: int, stop: int) -> dict:
        d = decide(ser, ser["nu"], step, phase, first, self.window, self.plan, steady, stop, self.scan_from)
        self.scan_from = d.pop("scan_from")
        return d
