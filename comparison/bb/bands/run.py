"""Band thickness of a finished DEM run folder: its profiles extracted over the measured window,
measured whole and by time groups, with the window's s/p, gap, overlaps and lift-off from
walls.dat and diag.dat."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from comparison.bb.bands.measure import (
    BIN_WIDTH,
    CENTRE,
    DEFINITIONS,
    GROUPS,
    RATE_FRACTION,
    SMOOTH,
    _number,
    band_widths,
    spread,
)
from comparison.bb.compare import WALL_OFFSET
from comparison.measure.extract import extract_run
from comparison.measure.profiles import Profiles
from dem.bb.policy import wall_series
from dem.runfolder import TRACTIONS, RunFolder, read_columns
from dem.stats import estimate
from dem.summary import overlap_regime
from theory.kit.errors import ParameterError
from theory.model import BED_FRACTION


def measure_run(run, *, groups=GROUPS, bin_width=BIN_WIDTH, start=0.0, rate_fraction=RATE_FRACTION,
                smooth=SMOOTH, centre=CENTRE, reader="numpy", cache_dir=None) -> dict:
    """Extract a finished run folder's profiles and measure them, whole and by time groups."""

    if isinstance(groups, bool) or not isinstance(groups, int) or groups < 2:
        raise ParameterError("groups", groups, "must be an integer >= 2 (time groups for the standard error)")
    start = _number("start", start, None, None, "must be a finite time >= 0")
    if start < 0:
        raise ParameterError("start", start, "must be a finite time >= 0")
    rf = run if isinstance(run, RunFolder) else RunFolder.open(run)
    sc = rf.scene
    if sc.case != "BB":
        raise ParameterError("case", sc.case, "bands measures BB runs (two bumpy walls)")
    yb, yt = rf.y_walls
    if yb is None or yt is None:
        raise ParameterError("RUN_DIR", str(rf.path), "summary.json lacks the wall heights")
    t0 = max(rf.t_steady or 0.0, start)          # the measured window: from here to the end of production
    first_step = int(math.ceil(t0 / rf.dt - 1e-9))
    prof = None
    cache = None
    if cache_dir is not None:
        cache = Path(cache_dir) / f"profiles-{rf.path.name}-bw{bin_width:g}-start{t0:.6g}.h5"
        if cache.is_file() and cache.stat().st_mtime >= (rf.path / "summary.json").stat().st_mtime:
            prof = Profiles.from_hdf5(cache)
    if prof is None:
        prof = extract_run(rf, contacts=None, bin_width=bin_width, block_frames=1, reader=reader,
                           start_step=first_step)
        if cache is not None:
            prof.to_hdf5(cache, {"bands_start": t0}, scene=sc)
    if prof.n_blocks < groups:
        raise ParameterError("groups", groups, f"exceeds the {prof.n_blocks} profile blocks of {rf.path}")
    off = WALL_OFFSET
    y = prof.y - (yb + off)
    col, dc = _columns(rf.walls), _columns(rf.path / "diag.dat")
    window = _window_series(col, dc, float(rf.summary.get("wall_area") or sc.dem.wall_area), t0)
    delta = window.get("delta", (yt - yb) - 2 * off)     # mean gap over the measured window, less d
    nu_bed = BED_FRACTION * sc.nu_s
    kw = dict(nu_bed=nu_bed, rate_fraction=rate_fraction, smooth=smooth, centre=centre)
    whole = band_widths(y, prof.u, prof.nu, delta, **kw)
    parts = []
    for idx in np.array_split(np.arange(prof.n_blocks), groups):
        q = prof._q({k: v[idx].sum(axis=0) for k, v in prof.sums.items()})
        parts.append(band_widths(y, q["u"], q["nu"], delta, **kw))
    keys = ["nu_centre", "rate_centre", "rate_ratio", "u_centre", "jump_bottom"]
    se, drift = {}, {}
    for k in keys:
        se[k], drift[k] = spread([p[k] for p in parts])
    for k in ("participation", "above_fraction", "centroid"):
        vals = [p["sheared"][k] for p in parts]
        se[f"sheared.{k}"], drift[f"sheared.{k}"] = spread(vals)
        whole["sheared"][f"{k}_groups_mean"] = float(np.nanmean(vals))
    for k in ("lo", "hi", "width", "nu", "rate_ratio"):
        se[f"plug.{k}"], drift[f"plug.{k}"] = spread([(p["plug"] or {}).get(k, math.nan) for p in parts])
    whole["plug_groups"] = sum(p["plug"] is not None for p in parts)
    for side in ("bottom", "top", "band"):
        for d in DEFINITIONS:
            se[f"{side}.{d}"], drift[f"{side}.{d}"] = spread([p[side][d] for p in parts])
    summ = rf.summary
    reg = summ.get("regime", {})
    sr = summ.get("stress_ratio", {})
    gap = summ.get("gap", {})
    return {
        "run": str(rf.path), "name": sc.name or rf.path.name, "U": sc.U, "H": sc.H, "psi": sc.psi,
        "e": sc.e, "epsilon": sc.epsilon, "nu_s": sc.nu_s, "nu_bed": nu_bed,
        "n_flow": summ.get("n_flow"), "wall_area": summ.get("wall_area"),
        "stress_ratio": window.get("stress_ratio", sr.get("mean")),
        "stress_ratio_se": window.get("stress_ratio_se", sr.get("se")),
        "stress_ratio_production": sr.get("mean"), "stress_ratio_production_se": sr.get("se"),
        "delta": delta, "delta_se": window.get("delta_se", gap.get("se")), "window": window,
        "gap_drift": {k: window.get(k) for k in ("first_half", "second_half")},
        "before_window": _before_window(col, dc, rf.t_steady or 0.0, t0),
        "whole": whole, "se": se, "drift": drift, "groups": groups, "start": t0,
        "frames": prof.n_frames, "t_production": summ.get("t_production"), "t_steady": rf.t_steady,
        "t_shear_begin": summ.get("t_shear_begin"),
        "regime": {k: reg.get(k) for k in ("max_overlap", "overlap_ok", "solid_fraction", "crystallised",
                                           "top_wall_lift_rows", "wall_in_contact", "steady_detected",
                                           "escaped_none", "in_theory_regime")},
        "wall_time_s": summ.get("wall_time_s"), "stop_reason": summ.get("stop_reason"),
        "profile": {"y": y.tolist(), "u_over_U": (prof.u / sc.U).tolist(), "nu": prof.nu.tolist()},
    }


def series_se(x) -> tuple[float, float]:
    """Mean and standard error of a walls.dat time series, by the estimator of summary.json
    (dem.stats.estimate: blocking or the autocorrelation sum, whichever is larger)."""

    x = np.asarray(x, dtype=float)
    e = estimate(x[np.isfinite(x)])
    return e.mean, e.se


def _columns(path) -> dict | None:
    """A walls.dat or diag.dat table as {column name: values}; None if there is no such file."""

    if path is None or not Path(path).is_file():
        return None
    return read_columns(path)


def _before_window(col, dc, ts, t0) -> dict:
    """What the window leaves out: the part of production (from ts) before t0 (gap range,
    largest overlap and when), from the walls.dat and diag.dat columns."""
    out = {"t_steady": ts}
    if t0 <= ts or col is None:
        return out
    if "time" in col and "gap" in col:
        m = (col["time"] > ts) & (col["time"] <= t0)
        if m.any():
            out.update(gap_min=float(col["gap"][m].min() - 1.0), gap_max=float(col["gap"][m].max() - 1.0))
    if dc is not None and "time" in dc and "max_overlap" in dc:
        k = (dc["time"] > ts) & (dc["time"] <= t0)
        if k.any():
            i = int(np.argmax(dc["max_overlap"][k]))
            out.update(max_overlap=float(dc["max_overlap"][k][i]), max_overlap_time=float(dc["time"][k][i]))
    return out


def _window_series(col, dc, area, t0) -> dict:
    """s/p, gap (delta = gap - 1), overlaps and lift-off over the measured window t > t0, from
    the walls.dat and diag.dat columns (the summary's numbers cover all of production, transient
    included)."""

    out = {}
    if col is None or not set(TRACTIONS.values()) <= set(col):
        return out
    ser = wall_series(col, area)           # s/p and the wall pressures as the harness has them
    m = ser["t"] > t0
    if m.sum() < 4:
        return out
    t = ser["t"][m]
    sp = ser["s_over_p"][m]
    gp = ser["gap"][m] - 1.0
    mid = 0.5 * (t[0] + t[-1])
    out["stress_ratio"], out["stress_ratio_se"] = series_se(sp)
    out["delta"], out["delta_se"] = series_se(gp)
    out.update(first_half=float(gp[t <= mid].mean()), second_half=float(gp[t > mid].mean()),
               sp_first_half=float(sp[t <= mid].mean()), sp_second_half=float(sp[t > mid].mean()),
               lift_rows=int(np.sum(ser["p_top"][m] <= 0.0)), t_begin=float(t[0]), t_end=float(t[-1]))
    if dc is not None and "time" in dc and "max_overlap" in dc:
        k = dc["time"] > t0
        if k.any():
            out.update(overlap_regime(dc["max_overlap"][k]))
            if "clear_bottom" in dc and "clear_top" in dc:
                out["min_clearance"] = float(min(dc["clear_bottom"][k].min(), dc["clear_top"][k].min()))
    return out


def in_regime(m) -> bool | None:
    """The dem regime rule (overlap below 1 % of d by :func:`dem.summary.overlap_regime`, no
    lift-off, not crystallised, steady state detected, no escape) with overlap, lift-off and
    escape taken over the measured window."""
    w, rg = m["window"], m["regime"]
    if "overlap_ok" not in w:
        return None

    return bool(w["overlap_ok"] and w.get("lift_rows", 1) == 0
                and w.get("min_clearance", 1.0) > 0 and not rg.get("crystallised")
                and rg.get("steady_detected") is not False)
