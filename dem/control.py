"""What the harness decides at each segment boundary: the control policy of a case.

The deck (run with ``-var control 1``) waits at the end of every segment of shear and
production until ``control.in`` carries that segment's step; the harness writes it with two
flags: ``steady`` (end the shear phase, start production) and ``stop`` (end production).  A
policy decides them from the rows of the table it watches up to that step only, so a run is
the same whatever the timing.

A policy is a class with the interface of :class:`ControlPolicy`; each case's Case names its
policy (dem/case.py): the plane shear between walls (BB) is :class:`dem.bb.policy.PlaneShearPolicy`,
the homogeneous simple shear (SS) :class:`dem.ss.policy.SimpleShearPolicy`.  The stop rule of
every case is :func:`dem.stats.reached_target`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import ClassVar

import numpy as np

from dem import stats
from dem.runfolder import CONTROL
from theory.kit.files import atomic_write

#: Production lasts at least this many windows and table rows before the error may stop it.
MIN_PROD_WINDOWS = 2
MIN_PROD_ROWS = 128


def write_control(folder: Path, steady: int, stop: int, step: int) -> None:
    """control.in for the segment boundary `step` (the deck waits for control_step >= its step).
    Whole or not there (a rename), not flushed to the disk: it matters only while LAMMPS runs."""
    atomic_write(Path(folder) / CONTROL, f"# written by the shearband harness at the segment boundary {step}\n"
                 f"variable steady equal {steady}\nvariable stop equal {stop}\n"
                 f"variable control_step equal {step}\n", fsync=False)


def phase_at(marks, step: int, default: str) -> str:
    """The phase of the segment that ends at `step`: that of the last mark before it (a mark at
    `step` itself opens the next segment)."""
    phase = default
    for ev, st, _ in marks:
        if st < step:
            phase = ev
    return phase


class ControlPolicy:
    """The interface of a case's control policy (subclass it, or write one with the same
    attributes and methods).

    ``table`` / ``columns``: the file the policy watches while LAMMPS runs, and its columns.
    ``series(rows)``: the watched quantities from the rows so far, as arrays keyed by name,
    ``"t"`` and ``"step"`` among them.  ``decide(series, step, phase, first, steady, stop)``: the
    decision at the boundary ``step`` (``phase`` the phase of the segment that ends there,
    ``first`` the first phase marks {phase: (step, time)}, ``steady``/``stop`` the flags so
    far), a dict with ``steady``, ``stop``, ``t_steady_window`` (the start of the window found
    steady, or None), ``t_now`` and the running estimate ``sp``, ``se`` (nan when none).
    ``horizon``: the length the progress bar starts from, in ``unit`` (simulated time, or the
    case's own measure of progress: :meth:`in_units`).  ``folder``: the run folder, for a policy
    that reads another table beside its own.
    """

    table: ClassVar[str]
    columns: ClassVar[tuple[str, ...]]
    #: Deck variables the harness sets (-var NAME VALUE).
    lammps_vars: ClassVar[dict] = {}
    #: The progress bar's unit, and the simulated time in it (:meth:`in_units`).
    unit = "t"

    def __init__(self, scene, plan, folder=None):
        self.scene, self.plan, self.folder = scene, plan, folder

    def series(self, rows: np.ndarray) -> dict:  # pragma: no cover - the interface
        raise NotImplementedError

    def decide(self, ser: dict, step: int, phase: str, first: dict, steady: int, stop: int) -> dict:
        raise NotImplementedError  # pragma: no cover - the interface

    @property
    def horizon(self) -> float:
        return self.plan.t_prep + self.plan.dem.max_time

    def in_units(self, t: float) -> float:
        """The simulated time `t` in the progress bar's unit."""
        return t

    def close(self) -> None:
        """Let go of what the policy holds open (after the run)."""

    def warm_up(self) -> None:
        """Load what the decisions and the summary will need, while LAMMPS starts (so that it
        does not wait for an import at a segment boundary): numpy.fft, for the errors."""
        stats.autocorrelation([0.0, 1.0, 2.0, 3.0])


def boundary_decision(ser: dict, step: int, phase: str, first: dict, window: float, dem, steady: int, stop: int,
                      scan_from, steady_start, production) -> dict:
    """The decision at the segment boundary `step` from the rows up to it, the same for every
    case: in shear, steady (end the shear phase) when ``steady_start(m, t, t_shear0,
    scan_from)`` -> (start of the window found steady or None, where to scan on) finds one; in
    production, stop when the standard error of s/p, ``production(m, mp)`` -> (mean, se, rows)
    over the production rows mp of the rows m up to `step`, is at most ``dem.target_se |s/p|``,
    after at least MIN_PROD_WINDOWS windows and MIN_PROD_ROWS rows.  A pure function of the
    data, so a run is reproducible whatever the timing."""
    m = ser["step"] <= step
    t = ser["t"][m]
    out = {"steady": steady, "stop": stop, "t_steady_window": None, "t_now": float(t[-1]) if len(t) else math.nan,
           "sp": math.nan, "se": math.nan, "scan_from": scan_from}
    if phase == "shear" and not steady and "shear" in first and len(t):
        start, out["scan_from"] = steady_start(m, t, first["shear"][1], scan_from)
        if start is not None:
            out["steady"], out["t_steady_window"] = 1, start
    if phase == "prod" and "prod" in first and len(t):
        t_prod0 = first["prod"][1]
        mean, se, n = production(m, t > t_prod0 + 1e-9)
        out["sp"], out["se"] = mean, se
        dur = out["t_now"] - t_prod0
        if (not stop and n >= MIN_PROD_ROWS and dur >= MIN_PROD_WINDOWS * window
                and stats.reached_target(mean, se, dem.target_se)):
            out["stop"] = 1
    return out


