"""Case SS (homogeneous simple shear): summary.json of a finished run, with why production
ended (:func:`production_stop_reason`, by the stop rule :func:`dem.stats.reached_target`).

s/p is the ratio of the means, -<P_xy>/<P_yy>; its standard error is that of the mean of the
linearised series (-P_xy - R P_yy)/<P_yy> (delta method, :func:`dem.ss.policy.ratio_estimate`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dem import order, stats
from dem.runfolder import read_table
from dem.ss import deck as deckmod
from dem.ss import frames as ss_analysis
from dem.ss.policy import nu_at_steps, ratio_estimate, series
from dem.summary import overlap_regime, provenance
from theory.kit.errors import RunFolderError
from theory.kit.scene import Scene


def production_stop_reason(sp: dict, p: deckmod.SSPlan) -> str:
    """Why production ended, from the estimate of s/p over it: "target_se" when its standard
    error met the target, else the limit the deck ran to (its t_prod, :attr:`SSPlan.max_time`):
    "max_time" when max_time is the shorter of the two limits, "max_strain" when max_strain is."""
    if stats.reached_target(sp["mean"], sp["se"], p.dem.target_se):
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
    pxx = ss["Pxx"][m] - nu_at_steps(diag, ss["step"][m]) * ss["drift_x"][m] ** 2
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
    t_end = float(ss["time"][-1])
    stop_reason = production_stop_reason(sp, p)
    band = a["banding"]
    regime = {
        **overlap_regime(diag[dm, 5]),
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
