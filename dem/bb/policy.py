"""The control policy of the plane shear between walls (BB): it watches walls.dat (s/p from the
wall forces, and the gap) and decides at each segment boundary by :func:`decide`, through the
rule every case shares (:func:`dem.control.boundary_decision`)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from dem import stats
from dem.control import ControlPolicy, boundary_decision
from dem.runfolder import WALLS_COLUMNS

#: Steady-state windows: max(T_WINDOW_MIN, T_WINDOW_STRAIN / U, T_WINDOW_GAP_STRAIN gap/U) time
#: units, the gap estimated as H pi/(6 NU_GAP): at least 5 d of wall travel and half a strain of
#: the whole gap per window, so that a thick layer (whose gap and profile relax over about one
#: gap/U) is not taken as steady while it still settles; H <= 11 keeps max(5, 5/U).
T_WINDOW_MIN = 5.0
T_WINDOW_STRAIN = 5.0
T_WINDOW_GAP_STRAIN = 0.5
NU_GAP = 0.6
#: Longest shear phase the harness allows before production starts anyway (the deck's t_shear).
T_SHEAR_MAX = 400.0


def wall_series(w: dict, area: float, p: float = 1.0) -> dict:
    """s/p, the wall pressures and the gap from walls.dat's columns (w: {column: values})."""
    s = (w["Fbot_x"] - w["Ftop_x"]) / (2.0 * area)
    return {"t": w["time"], "s_over_p": s / p, "p_top": w["Ftop_y"] / area, "p_bottom": -w["Fbot_y"] / area,
            "gap": w["gap"], "step": w["step"]}


def wall_controls(ser: dict, m) -> tuple[np.ndarray, np.ndarray]:
    """The control series of s/p over the rows ``m`` of :func:`wall_series` (for
    :func:`dem.stats.control_variates`) and their known long-run means: the bottom and top wall
    pressures (p = 1) and the top wall's velocity, d gap/dt at the rows' median interval (0)."""
    t = np.asarray(ser["t"])[m]
    step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    gap = np.asarray(ser["gap"], dtype=float)[m]
    v = np.gradient(gap) / step if len(gap) > 1 else np.zeros_like(gap)
    return (np.column_stack([np.asarray(ser["p_bottom"])[m], np.asarray(ser["p_top"])[m], v]),
            np.array([1.0, 1.0, 0.0]))


def steady_window(U: float, H: float) -> float:
    """Length of one steady-state window for a scene of velocity U and hold-up H."""
    if U <= 0:
        return T_WINDOW_MIN
    gap = H * math.pi / (6.0 * NU_GAP)
    return max(T_WINDOW_MIN, T_WINDOW_STRAIN / U, T_WINDOW_GAP_STRAIN * gap / U)


def decide(ser: dict, step: int, phase: str, first: dict, window: float, dem, steady: int, stop: int,
           scan_from: float | None = None) -> dict:
    """The plane-shear decision at the segment boundary `step`, from the walls.dat rows up to it
    (:func:`boundary_decision`): steady when two consecutive windows of s/p and of the gap agree
    (:func:`dem.stats.steady_scan`); the error of s/p that of the series of s/p from the wall
    forces.  `scan_from` (the "scan_from" of the previous decision) only saves work: the
    steady-state windows already complete and rejected."""

    def steady_start(m, t, t0, scan_from):
        return stats.steady_scan(t, [ser["s_over_p"][m], ser["gap"][m]], window, t0, scan_from)

    def production(m, mp):
        est = stats.estimate(ser["s_over_p"][m][mp])
        return est.mean, est.se, est.n

    return boundary_decision(ser, step, phase, first, window, dem, steady, stop, scan_from, steady_start, production)


class PlaneShearPolicy(ControlPolicy):
    """Plane shear between two walls (BB): watches walls.dat, decides by :func:`decide`."""

    table = "walls.dat"
    columns = WALLS_COLUMNS
    #: Deck variables the harness sets (-var NAME VALUE): the longest shear phase.
    lammps_vars: ClassVar[dict] = {"t_shear": repr(T_SHEAR_MAX)}

    def __init__(self, scene, plan, folder=None):
        super().__init__(scene, plan, folder)
        self.window = steady_window(scene.U, scene.H)
        self.scan_from = None  # where the steady-state scan goes on (only saves work)

    @property
    def horizon(self) -> float:
        return self.plan.t_prep + 4 * self.window + self.plan.dem.max_time

    def series(self, rows: np.ndarray) -> dict:
        return wall_series({c: rows[:, k] for k, c in enumerate(self.columns)}, self.plan.wall_area)

    def decide(self, ser: dict, step: int, phase: str, first: dict, steady: int, stop: int) -> dict:
        d = decide(ser, step, phase, first, self.window, self.plan.dem, steady, stop, self.scan_from)
        self.scan_from = d.pop("scan_from")
        return d
