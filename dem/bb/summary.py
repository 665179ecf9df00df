"""summary.json: what a finished run measured, whether it is in the regime of the theory, and
what made it.

The plane shear between walls (BB) is :func:`plane_shear_summary`, the summary function its
Case names (dem/cases.py); its keys are described in dem/RUNFOLDER.md, and it ends with the keys
of every case's summary (:func:`dem.summary.provenance`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dem import order, stats
from dem.bb import walls as wallmod
from dem.bb.deck import wall_geometry
from dem.bb.policy import wall_controls, wall_series
from dem.runfolder import RunFolder
from dem.summary import overlap_regime, provenance
from theory.kit.errors import RunFolderError
from theory.kit.scene import Scene


def plane_shear_summary(folder: Path, scene: Scene, p, state: dict) -> dict:
    """The summary of a plane-shear run between walls (BB)."""
    rf = RunFolder(folder)
    w = rf.table("walls.dat")
    ser = wall_series(w, p.wall_area)
    t0 = state["t_prod_begin"]
    m = ser["t"] > t0 + 1e-9
    sp = stats.estimate(ser["s_over_p"][m])
    sp_cv = stats.estimate(stats.control_variates(ser["s_over_p"][m], *wall_controls(ser, m)))
    pt, pb = stats.estimate(ser["p_top"][m]), stats.estimate(ser["p_bottom"][m])
    gap = stats.estimate(ser["gap"][m])
    yb, yt = stats.blocked_se(w["y_wall_bottom"][m]), stats.blocked_se(w["y_wall_top"][m])  # means only
    diag = rf.table("diag.dat")
    dm = diag["time"] > t0 + 1e-9
    clear_min = float(min(diag["clear_bottom"][dm].min(), diag["clear_top"][dm].min())) if dm.any() else math.nan
    lift_rows = int(np.sum(w["Ftop_y"][m] <= 0.0))
    t_end = float(ser["t"][-1]) if len(ser["t"]) else math.nan
    t_prod = t_end - t0
    stop_reason = "target_se" if stats.reached_target(sp.mean, sp.se, p.dem.target_se) else "max_time"
    steps_total = int(w["step"][-1]) if len(w["step"]) else 0
    regime = {
        **overlap_regime(diag["max_overlap"][dm]),
        "min_clearance": clear_min,
        "escaped_none": bool(clear_min > 0),
        "top_wall_lift_rows": lift_rows,
        "wall_in_contact": lift_rows == 0,
        "steady_detected": bool(state.get("steady_detected", False)),
    }
    try:  # the last frames, read once: for the order check and the count of flowing spheres
        frames = order.last_frames(folder / "production.dump", 5)
    except (OSError, ValueError, IndexError):
        frames = []
    try:
        lo = order.layer_order(frames, p.Lx, p.Lz)
    except (ValueError, IndexError):
        lo = {"q6_mean": math.nan, "solid_fraction": math.nan}
    regime.update(lo)
    n_dumped = int(np.sum(frames[-1]["type"] == 1)) if frames else -1
    if n_dumped != p.n_flow:
        raise RunFolderError(str(folder), f"production.dump holds {n_dumped} flowing spheres, the deck asked for "
                             f"{p.n_flow} (insertion incomplete?)")
    regime["solid_fraction_limit"] = order.CRYSTAL_FRACTION
    regime["crystallised"] = bool(lo["solid_fraction"] > order.CRYSTAL_FRACTION)
    geometry = wall_geometry(folder, p)
    regime["in_theory_regime"] = bool(regime["overlap_ok"] and regime["escaped_none"] and regime["wall_in_contact"]
                                      and regime["steady_detected"] and not regime["crystallised"])
    return {
        "complete": True,
        "stress_ratio": sp.as_dict(),
        "stress_ratio_control_variates": {
            **sp_cv.as_dict(), "definition": "the walls' s/p less its regression on the two wall pressures and the "
            "top wall's velocity (known long-run means p, p, 0): dem.stats.control_variates; not the stop rule's (its "
            "error is too small at H = 10: docs/results/se-calibration-validate-bb-small.md)"},
        "pressure_measured": {"top": pt.as_dict(), "bottom": pb.as_dict(), "imposed": 1.0},
        "gap": {**gap.as_dict(), "definition": "y_wall_top - y_wall_bottom: distance between the centre planes "
                "(mean centre heights) of the two walls' spheres, in d",
                "y_wall_bottom": yb.mean, "y_wall_top": yt.mean},
        "t_steady": t0,
        "t_shear_begin": state.get("t_shear_begin"),
        "t_production": t_prod,
        "step_production_begin": state.get("step_prod_begin"),
        "n_flow": p.n_flow,
        "n_wall": p.n_wall,
        "n_wall_bottom": p.bottom.n,
        "n_wall_top": p.top.n,
        "wall_area": p.wall_area,
        "Lx": p.Lx,
        "Lz": p.Lz,
        "steps": steps_total,
        "wall_time_s": state.get("wall_time_s", math.nan),
        "harness_cpu_s": state.get("harness_cpu_s", math.nan),
        "dt": p.dt,
        "collision_time": p.t_c,
        "stop_reason": stop_reason,
        "target_se": p.dem.target_se,
        "max_time": p.dem.max_time,
        "timestep_between_frames": p.n_dump,
        "time_between_frames": p.n_dump * p.dt,
        "walls": {
            "layout": p.bottom.layout,
            "psi": scene.psi,
            "psi_realised": {"bottom": p.bottom.psi, "top": p.top.psi},
            "psi_convention": p.dem.psi_convention or "density",
            "psi_by_convention": geometry,
            "mu_wall": p.scene.mu if p.dem.mu_wall is None else p.dem.mu_wall,
            "density_target": wallmod.density_from_psi(scene.psi),
            "density_realised": {"bottom": p.bottom.density, "top": p.top.density},
            "largest_hole": {k: geometry[k]["largest_hole_radius"] for k in ("bottom", "top")},
            "plane_load_share": {"normal": 0.0, "shear": 0.0,
                                 "why": "no hole of the arrays admits a flowing sphere to the plane (largest "
                                        "hole < d); min_clearance > 0 confirms it for this run"},
        },
        "regime": regime,
        **provenance(folder, scene, state),
    }
