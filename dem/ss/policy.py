"""Case SS (homogeneous simple shear): its control policy and its summary; dem.runner runs it.

The same handshake as BB (:mod:`dem.runner`): at the end of every segment the deck waits for
``control.in`` stamped with that segment's step, and the harness decides from the ss.dat and
diag.dat rows up to that step only, so a run is deterministic whatever the timing.  Shear
ends when two consecutive windows of WINDOW_STRAIN strain agree in s/p and nu (dem.stats) and
the mean P_yy over them is p within their error (the height controller has settled);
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

from theory.kit.scene import Scene

from dem import order, stats
from dem.ss import frames as ss_analysis
from dem.ss import deck as deckmod
from dem.control import ControlPolicy, boundary_decision
from theory.kit.errors import RunFolderError
from dem.runfolder import TableTail, read_table
from dem.bb.summary import OVERLAP_LIMIT, provenance

#: Steady-state windows, in strain (and at least T_WINDOW_MIN time units).
WINDOW_STRAIN = 0.5
T_WINDOW_MIN = 2.0
#: Longest shear phase before production starts anyway, in strain.
S_SHEAR_MAX = 10.0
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


def _nu_at_steps(d: np.ndarray, steps) -> np.ndarray:
    """diag.dat's volume fraction at the given steps (nan where it has no row), d its rows."""
    steps = np.asarray(steps, float)
    out = np.full(len(steps), math.nan)
    if len(d):  # the last row of a step (a resumed run writes its first step again)
        k = np.searchsorted(d[:, 0], steps, side="right") - 1
        ok = k >= 0
        ok[ok] = d[k[ok], 0] == steps[ok]
        out[ok] = d[k[ok], 3]
    return out


def decide(ss: dict, nu: np.ndarray, step: int, phase: str, first: dict, win: float, p, steady: int, stop: int,
           scan_from) -> dict:
    """The SS decision at the segment boundary `step` (:func:`dem.control.boundary_decision`):
    steady when two consecutive windows agree in s/p and nu and the mean P_yy over them is p
    within their error; the error of s/p that of the ratio of the means."""
    ss = ss if "t" in ss else {**ss, "t": ss["time"]}

    def steady_start(m, t, t0, scan_from):
        ok = np.isfinite(nu[m])
        sp = -ss["Pxy"][m] / ss["Pyy"][m]
        start, scan_from = stats.steady_scan(t[ok], [sp[ok], nu[m][ok]], win, t0, scan_from)
        if start is not None and not _pressure_settled(t, ss["Pyy"][m], start, win):
            return None, start + win / 2  # the windows agree but the box still moves: look further on
        return start, scan_from

    def production(m, mp):
        est = ratio_estimate(-ss["Pxy"][m][mp], ss["Pyy"][m][mp])
        return est["mean"], est["se"], est["n_samples"]

    return boundary_decision(ss, step, phase, first, win, p.dem, steady, stop, scan_from, steady_start, production)


def _pressure_settled(t, pyy, start: float, win: float) -> bool:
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
        ss["nu"] = _nu_at_steps(self._diag.update(), ss["step"])
        return ss

    def decide(self, ser: dict, step: int, phase: str, first: dict, steady: int, stop: int) -> dict:
        d = decide(ser, ser["nu"], step, phase, first, self.window, self.plan, steady, stop, self.scan_from)
        self.scan_from = d.pop("scan_from")
        return d


# ---------------------------------------------------------------------------- summary
def production_stop_reason(sp: dict, p: deckmod.SSPlan) -> str:
    """Why production ended, from the estimate of s/p over it: "target_se" when its standard
    error met the target, else the limit the deck ran to (its t_prod, :attr:`SSPlan.max_time`):
    "max_time" when max_time is the shorter of the two limits, "max_strain" when max_strain is."""
    if math.isfinite(sp["se"]) and sp["se"] <= p.dem.target_se * abs(sp["mean"]):
        return "target_se"
    if p.dem.max_time is not None and p.dem.max_time < p.dem.max_strain / p.gamma_dot:
        return "max_time"
    return "max_strain"


def summarise(folder: Path, scene: Scene, p: deckmod.SSPlan, state: dict) -> dict:
    folder = Path(folder)
    ss = series(folder)
    t0 = state["t_prod_begin"]
    m = ss["time"] > t0 + 1e-9
    diag = read_table(folder / "diag.dat", deckmod.DIAG_COLUMNS)
    dm = diag[:, 1] > t0 + 1e-9 if len(diag) else np.zeros(0, bool)
    pxy, pyy = ss["Pxy"][m], ss["Pyy"][m]
    sp = ratio_estimate(-pxy, pyy)
    # compute pressure's kinetic P_xx includes the box's uniform drift in x: nu drift^2 off
    pxx = ss["Pxx"][m] - _nu_at_steps(diag, ss["step"][m]) * ss["drift_x"][m] ** 2
    p_mean = stats.estimate((pxx + pyy + ss["Pzz"][m]) / 3.0)
    pyy_est = stats.estimate(pyy)
    # I = gamma_dot d (rho/P_yy)^(1/2), by the delta method about the mean P_yy
    i_meas = p.gamma_dot / math.sqrt(pyy_est.mean)
    i_est = stats.estimate(i_meas * (1.0 - 0.5 * (pyy - pyy_est.mean) / pyy_est.mean))
    nu = stats.estimate(diag[dm, 3])
    temp = stats.estimate(ss["T"][m])
    a = ss_analysis.analyse(folder, p.gamma_dot, ss_analysis.frames_per_block(p.n_dump, p.dt, p.gamma_dot))
    if a["n_spheres"] != p.n:
        raise RunFolderError(str(folder), f"production.dump holds {a['n_spheres']} spheres, the deck asked for {p.n} "
                             "(insertion incomplete?)")
    slope = stats.estimate(a["profile_slopes"])
    max_overlap = float(diag[dm, 5].max()) if dm.any() else math.nan
    t_end = float(ss["time"][-1])
    stop_reason = production_stop_reason(sp, p)
    band = a["banding"]
    regime = {
        "max_overlap": max_overlap, "overlap_limit": OVERLAP_LIMIT, "overlap_ok": bool(max_overlap <= OVERLAP_LIMIT),
        "q6_mean": a["q6_mean"], "solid_fraction": a["solid_fraction"],
        "solid_fraction_limit": order.CRYSTAL_FRACTION,
        "crystallised": bool(a["solid_fraction"] > order.CRYSTAL_FRACTION),
        "banded": band["banded"], "banding": {k: v for k, v in band.items() if k != "profile"},
        "steady_detected": bool(state.get("steady_detected", False)),
    }
    regime["homogeneous_simple_shear"] = bool(regime["overlap_ok"] and not regime["crystallised"]
                                              and not regime["banded"] and regime["steady_detected"])
    return {
        "complete": True,
        "case": "SS",
        "stress_ratio": {**sp, "definition": "-<P_xy>/<P_yy>: shear stress over the imposed normal stress"},
        "volume_fraction": nu.as_dict(),
        "inertial_number": {**i_est.as_dict(), "imposed": scene.I,
                            "definition": "gamma_dot d (rho/<P_yy>)^(1/2), with the measured P_yy"},
        "temperature": {**temp.as_dict(), "definition": "T/(p/rho): one third of the mean square velocity about "
                        "the local mean gamma_dot (y - ylo) + the box's uniform drift (compute temp/deform, 3N-3 "
                        "degrees of freedom counted back to 3N, the drift taken off)",
                        "from_dumps": float(np.mean(a["temperature_frames"]))},
        "pressure_measured": {**pyy_est.as_dict(), "imposed": 1.0, "component": "P_yy (gradient direction)",
                              "mean_normal_stress": p_mean.as_dict()},
        "shear_rate": {"mean": p.gamma_dot, "se": 0.0, "n_samples": a["n_frames"], "se_reliable": True,
                       "imposed": p.gamma_dot, "profile_slope": slope.as_dict(),
                       "definition": "gamma_dot d (rho/p)^(1/2), p the imposed pressure: exact by the Lees-Edwards "
                                     "kinematics (the box's tilt rate over its height); profile_slope, the slope of "
                                     "the binned u_x(y) of the dump frames, checks it"},
        "normal_stresses": {"Pxx": stats.estimate(pxx).as_dict(), "Pzz": stats.estimate(ss["Pzz"][m]).as_dict()},
        "velocity_profile": band["profile"],
        "strain_production": (t_end - t0) * p.gamma_dot,
        "strain_total": (t_end - p.t_prep) * p.gamma_dot,
        "t_steady": t0,
        "t_production": t_end - t0,
        "n_spheres": p.n,
        "n_frames": a["n_frames"],
        "steps": int(ss["step"][-1]),
        "dt": p.dt, "collision_time": p.t_c,
        "wall_time_s": state.get("wall_time_s", math.nan),
        "harness_cpu_s": state.get("harness_cpu_s", math.nan),
        "stop_reason": stop_reason, "target_se": p.dem.target_se, "max_strain": p.dem.max_strain,
        "max_time": p.dem.max_time,
        "control": {"gain_per_strain": deckmod.GAIN, "controlled": "P_yy", "shear_rate_follows_height": True},
        "regime": regime,
        **provenance(folder, scene, state),
    }
