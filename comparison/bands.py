"""Band thickness of BB flows with (or without) a central erodible bed: ``shearband bands``.

At large hold-up and small U the theory splits a BB flow into a central erodible bed at
``nu_bed = 0.99 nu_s`` and two BE bands, each sheared at U/2 (the transition of Fig. 6,
:mod:`theory.transition`).  This module measures, in the binned DEM profiles of such runs,
how thick the sheared layer next to each wall is, by four definitions, and sets the result
beside the theory and the paper's stated BE slopes.

Frame: the theory's, ``y`` from the plane tangent to the bottom wall spheres (0) to the one
tangent to the top wall spheres (``delta``, the centre-plane gap less one diameter), as in
:mod:`comparison.compare`.  ``u`` is the mean flow velocity, ``nu`` the volume fraction.

Definitions of the thickness ``b`` of the band at one wall (each is measured from the wall
towards the unsheared region; a profile sheared uniformly across the gap gives ``b = delta/2``
by every definition, so the two bands fill the gap; the unsheared region, the *plug*, need not
be central: the DEM may put it against one wall):

``rate``
    the local shear rate is the velocity difference over ``smooth`` (1 d) centred on y; from
    each wall the band ends where the rate first falls below ``rate_fraction`` (0.5) of its
    value at that wall (the rate over the first ``smooth``).  A wall whose own rate is below
    0.1 of the mean rate (gather's bed criterion) moves with the plug: it has no band.  The plug
    lies between the two band edges; none (both ``b = delta/2``) when they leave less than
    ``2 smooth`` between them.
``integral``
    ``b = 2 int_0^{y_p} (u_p - u)/(u_p - u_w) dy`` for the bottom band (mirrored for the top),
    with ``u_w`` the velocity of the flowing material at the wall plane, ``u_p`` the mean
    velocity of the plug and ``y_p`` its middle (without a plug: the mean over the central
    window and delta/2).  A linear band of thickness b next to a plug gives exactly b.
``u90``
    ``y90 / 0.9``, with ``y90`` the distance from the wall at which the velocity has changed by
    90 % of its jump ``u_p - u_w``; divided by 0.9 so that a linear band gives its thickness.
    (``integral`` and ``u90`` are not measured at a wall whose jump is below ``MIN_JUMP`` of
    the whole velocity difference: it moves with the plug.)  The band of a run is the mean of
    its two walls' bands, or the one band where a wall has none.
``nu``
    the dense region is the widest connected region (at least ``2 smooth``) where nu, as a
    running mean over ``smooth``, is at least ``nu_bed``; the band ends where it begins.  No
    such region: ``b = delta/2``.

Sheared width wherever the shear is (the DEM's shear zone can sit inside the gap, away from
both walls, and wander): ``participation`` = ``(int |du/dy| dy)^2 / int (du/dy)^2 dy`` with the
rate over ``smooth`` (the gap for uniform shear, ``b1 + b2`` for two linear bands, each edge
next to a plug adding ``smooth/6``), and ``above_fraction``, the total thickness where the rate
is at least ``rate_fraction`` of its largest value; ``centroid``, the height of the mean of
``(du/dy)^2``.  Half of either is set beside the theory's band at U/2 (two bands).

Also: the centre volume fraction (mean over the central window, ``|y - delta/2| <=
centre``, 2 d), the centre shear rate (least-squares slope of u there) and its ratio to the
mean rate ``(u(delta) - u(0))/delta``.  The bed criterion of :mod:`comparison.sweeps`
(centre rate below 0.1 of the mean rate) is reported as ``bed_by_rate``, ``nu_c >= nu_bed`` as
``bed_by_nu``.

Uncertainty: production is split into ``groups`` (8) contiguous time groups of the profile
blocks; every number is computed on each group's profile and its standard error is the
spread of the group values over sqrt(groups).  The value reported is that of the whole
production's profile.  ``drift`` is the mean of the last half of the groups less that of the
first half, a check of steady state.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np

from theory.errors import ParameterError

DEFINITIONS = ("integral", "u90", "rate", "nu")
SHEARED = ("participation", "above_fraction")
#: Defaults of the measurement (see the module docstring).
RATE_FRACTION = 0.5
SMOOTH = 1.0
CENTRE = 2.0
U_FRACTION = 0.9
GROUPS = 8
BIN_WIDTH = 0.25
#: A band whose velocity jump is below this share of the whole difference is not measured
#: (integral, u90): its wall moves with the plug.
MIN_JUMP = 0.1
#: A bed at exactly nu_bed (the theory's) counts as dense despite the rounding of its running mean.
NU_ROUNDING = 1e-9
#: The sweeps' bed criterion: centre shear rate below this fraction of the mean rate.
BED_RATE_FRACTION = 0.1
#: The dem harness's overlap limit (dem.summary.OVERLAP_LIMIT), in d.
OVERLAP_LIMIT = 0.01
#: The paper's BE slopes d(delta/d)/d(U/(p/rho)^(1/2)), Sec. III (Fig. 3b).
PAPER_BE_SLOPES = (30.0, 45.0)


def _number(name, value, lo=None, hi=None, allowed=""):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, allowed or "must be a number") from None
    if not math.isfinite(v) or (lo is not None and v <= lo) or (hi is not None and v >= hi):
        raise ParameterError(name, value, allowed)
    return v


# ---------------------------------------------------------------------- one profile
def band_widths(y, u, nu, delta, *, nu_bed, rate_fraction=RATE_FRACTION, smooth=SMOOTH, centre=CENTRE,
                u_fraction=U_FRACTION) -> dict:
    """Band thickness at each wall by every definition, the plug and the centre numbers, of one
    profile.

    ``y``: bin centres in the theory frame (bins outside [0, delta] are ignored), ``u``: flow
    velocity, ``nu``: volume fraction, ``delta``: the gap.  Returns ``bottom`` and ``top``
    (definition -> thickness), ``band`` (their mean), ``plug`` (the unsheared region: ``lo``,
    ``hi``, ``width``, ``u``, ``nu``, ``rate_ratio``, or None), ``dense`` (the region of
    nu >= nu_bed, or None), ``jump_bottom``/``jump_top`` (share of the velocity difference
    across each band), ``u_wall_bottom``, ``u_wall_top``, ``u_centre``, ``nu_centre``,
    ``rate_centre``, ``rate_mean``, ``rate_ratio``, ``bed_by_rate``, ``bed_by_nu``.
    """
    delta = _number("delta", delta, 0, None, "must be a finite gap > 0, in d")
    nu_bed = _number("nu_bed", nu_bed, 0, 1, "must lie in (0, 1)")
    rate_fraction = _number("rate_fraction", rate_fraction, 0, 1, "must lie in (0, 1)")
    u_fraction = _number("u_fraction", u_fraction, 0, 1, "must lie in (0, 1)")
    smooth = _number("smooth", smooth, 0, delta / 4, f"must lie in (0, delta/4) = (0, {delta / 4:.4g}) d")
    centre = _number("centre", centre, 0, delta / 2, f"must lie in (0, delta/2) = (0, {delta / 2:.4g}) d")
    y, u, nu = (np.asarray(a, dtype=float).ravel() for a in (y, u, nu))
    if not (len(y) == len(u) == len(nu)):
        raise ParameterError("profile", f"{len(y)}, {len(u)}, {len(nu)}", "y, u and nu must have the same length")
    m = np.isfinite(y) & np.isfinite(u) & np.isfinite(nu) & (y >= 0) & (y <= delta)
    if m.sum() < 8:
        raise ParameterError("profile", int(m.sum()), "needs at least 8 finite bins inside the gap [0, delta]")
    y, u, nu = y[m], u[m], nu[m]
    o = np.argsort(y)
    y, u, nu = y[o], u[o], nu[o]
    if np.max(np.diff(y)) > min(smooth, centre):
        raise ParameterError("profile", float(np.max(np.diff(y))), f"bins must be finer than smooth and centre "
                             f"({min(smooth, centre):g} d)")
    h = min(0.01, delta / 4000)
    g = np.linspace(0.0, delta, int(round(delta / h)) + 1)
    uf = _extrapolate(g, y, u)
    nf = _extrapolate(g, y, nu)
    win = np.abs(g - delta / 2) <= centre
    u_mid = float(np.trapezoid(uf[win], g[win]) / (g[win][-1] - g[win][0]))
    nu_c = float(np.trapezoid(nf[win], g[win]) / (g[win][-1] - g[win][0]))
    wb = np.abs(y - delta / 2) <= centre
    rate_c = float(np.polyfit(y[wb], u[wb], 1)[0]) if wb.sum() >= 2 else math.nan
    u_w0, u_w1 = float(uf[0]), float(uf[-1])
    rate_mean = (u_w1 - u_w0) / delta
    ratio = rate_c / rate_mean if rate_mean != 0 else math.nan
    # shear rate over `smooth`, centred (the window inside the gap: nearest value within smooth/2 of a wall)
    yc = np.clip(g, smooth / 2, delta - smooth / 2)
    rate = (np.interp(yc + smooth / 2, g, uf) - np.interp(yc - smooth / 2, g, uf)) / smooth
    r_ref = float(np.max(np.abs(rate)))
    plug = _plug(g, rate, abs(u_w1 - u_w0) / delta, rate_fraction, smooth, delta)
    # the sheared width wherever the shear is: participation width and width above the fraction
    r1, r2 = float(np.trapezoid(np.abs(rate), g)), float(np.trapezoid(rate ** 2, g))
    sheared = {"participation": r1 ** 2 / r2 if r2 > 0 else math.nan,
               "above_fraction": float(np.trapezoid((np.abs(rate) >= rate_fraction * r_ref).astype(float), g))
               if r_ref > 0 else math.nan,
               "centroid": float(np.trapezoid(g * rate ** 2, g) / r2) if r2 > 0 else math.nan}
    nus = _running_mean(g, nf, smooth, delta)
    dense = _longest_run(g, nus >= nu_bed - NU_ROUNDING, 2 * smooth)
    if plug is not None:
        sel = (g >= plug[0]) & (g <= plug[1])
        span = g[sel][-1] - g[sel][0]
        u_p = float(np.trapezoid(uf[sel], g[sel]) / span)
        y_p = 0.5 * (plug[0] + plug[1])
        r_p = (np.interp(plug[1], g, uf) - np.interp(plug[0], g, uf)) / (plug[1] - plug[0])
        plug_info = {"lo": plug[0], "hi": plug[1], "width": plug[1] - plug[0], "u": u_p,
                     "nu": float(np.trapezoid(nf[sel], g[sel]) / span),
                     "rate_ratio": float(r_p / rate_mean) if rate_mean else math.nan}
    else:
        u_p, y_p, plug_info = u_mid, delta / 2, None
    out = {"bottom": {}, "top": {}}
    total = u_w1 - u_w0
    jumps = {"bottom": (u_p - u_w0) / total if total else math.nan,
             "top": (u_w1 - u_p) / total if total else math.nan}
    for side in ("bottom", "top"):
        if side == "bottom":
            s, uu, uw, sel = g, uf, u_w0, g <= y_p
        else:
            s, uu, uw, sel = delta - g[::-1], uf[::-1], u_w1, (delta - g[::-1]) <= delta - y_p
        res = out[side]
        jump = u_p - uw
        if not (abs(jumps[side]) >= MIN_JUMP):
            res["integral"] = res["u90"] = math.nan      # this wall moves with the plug: no band to measure
        else:
            f = (uu[sel] - uw) / jump                    # 0 at the wall, 1 in the plug
            res["integral"] = float(2.0 * np.trapezoid(1.0 - f, s[sel]))
            k = np.nonzero(f >= u_fraction)[0]
            res["u90"] = float(s[sel][k[0]] / u_fraction) if len(k) else math.nan
        res["rate"] = (plug[0] if side == "bottom" else delta - plug[1]) if plug is not None else delta / 2
        if res["rate"] == 0.0:
            res["rate"] = math.nan                       # this wall moves with the plug: no band
        res["nu"] = (dense[0] if side == "bottom" else delta - dense[1]) if dense is not None else delta / 2
    # one band per wall; a wall that moves with the plug has none, and the band is the other one
    out["band"] = {k: _nanmean2(out["bottom"][k], out["top"][k]) for k in DEFINITIONS}
    out.update(sheared=sheared, plug=plug_info, dense=None if dense is None else {"lo": dense[0], "hi": dense[1],
                                                                 "width": dense[1] - dense[0]},
               jump_bottom=jumps["bottom"], jump_top=jumps["top"], rate_reference=r_ref,
               u_wall_bottom=u_w0, u_wall_top=u_w1, u_centre=u_mid, nu_centre=nu_c, rate_centre=rate_c,
               rate_mean=rate_mean, rate_ratio=ratio, delta=delta, nu_bed=nu_bed,
               bed_by_rate=bool(abs(ratio) < BED_RATE_FRACTION), bed_by_nu=bool(nu_c >= nu_bed - NU_ROUNDING))
    return out


def _nanmean2(a, b):
    v = [x for x in (a, b) if math.isfinite(x)]
    return float(sum(v) / len(v)) if v else math.nan


def _extrapolate(x, xp, fp):
    """Piecewise-linear through the bins, extended linearly beyond the outer bin centres."""
    j = np.clip(np.searchsorted(xp, x) - 1, 0, len(xp) - 2)
    t = (x - xp[j]) / (xp[j + 1] - xp[j])
    return fp[j] + t * (fp[j + 1] - fp[j])


def _running_mean(g, f, width, delta):
    """Mean of f over [y - w/2, y + w/2] within the gap, at every point of the fine grid g."""
    lo = np.clip(g - width / 2, 0.0, delta)
    hi = np.clip(g + width / 2, 0.0, delta)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(g))])
    return (np.interp(hi, g, cum) - np.interp(lo, g, cum)) / (hi - lo)


def _plug(g, rate, r_mean, fraction, smooth, delta):
    """The unsheared region between the two bands of the rate definition, or None.

    From each wall the band ends where the shear rate first falls below ``fraction`` of its
    value at that wall (the rate over the first ``smooth``); a wall whose own rate is below
    ``BED_RATE_FRACTION`` of the mean rate ``r_mean`` (the bed criterion of gather) moves with
    the plug (band 0).  No plug when the two bands leave less than ``2 smooth`` between them."""
    if not r_mean > 0:
        return None
    edges = []
    for side in ("bottom", "top"):
        r = np.abs(rate if side == "bottom" else rate[::-1])
        s = g if side == "bottom" else delta - g[::-1]
        k0 = int(np.searchsorted(s, smooth / 2))
        r_wall = r[k0]
        if r_wall < BED_RATE_FRACTION * r_mean:
            edges.append(0.0)
            continue
        k = np.nonzero(r[k0:] < fraction * r_wall)[0]
        edges.append(float(0.5 * (s[k0 + k[0] - 1] + s[k0 + k[0]])) if len(k) else delta)
    lo, hi = edges[0], delta - edges[1]
    return (lo, hi) if hi - lo >= 2 * smooth else None


def _longest_run(g, flag, min_width):
    """(lo, hi) of the widest connected run of True on the grid g (edges halfway between points),
    or None when it is narrower than ``min_width``."""
    if not flag.any():
        return None
    f = np.concatenate([[False], flag, [False]]).astype(int)
    d = np.diff(f)
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1
    edge = lambda i, j: (g[i] + g[j]) / 2                          # noqa: E731
    best = None
    for a, b in zip(starts, ends):
        lo = g[0] if a == 0 else edge(a - 1, a)
        hi = g[-1] if b == len(g) - 1 else edge(b, b + 1)
        if best is None or hi - lo > best[1] - best[0]:
            best = (float(lo), float(hi))
    return best if best[1] - best[0] >= min_width else None


# ---------------------------------------------------------------------- a run folder
def measure_run(run, *, groups=GROUPS, bin_width=BIN_WIDTH, start=0.0, rate_fraction=RATE_FRACTION,
                smooth=SMOOTH, centre=CENTRE, reader="numpy", cache_dir=None) -> dict:
    """Extract a finished run folder's profiles and measure them, whole and by time groups."""
    from .extract import extract_run
    from .profiles import Profiles
    from dem.runfolder import RunFolder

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
    off = 0.5
    y = prof.y - (yb + off)
    col, dc = _columns(rf.walls), _columns(rf.path / "diag.dat")
    window = _window_series(col, dc, float(rf.summary.get("wall_area") or sc.dem.wall_area), t0)
    delta = window.get("delta", (yt - yb) - 2 * off)     # mean gap over the measured window, less d
    nu_bed = 0.99 * sc.nu_s
    kw = dict(nu_bed=nu_bed, rate_fraction=rate_fraction, smooth=smooth, centre=centre)
    whole = band_widths(y, prof.u, prof.nu, delta, **kw)
    parts = []
    for idx in np.array_split(np.arange(prof.n_blocks), groups):
        q = prof._q({k: v[idx].sum(axis=0) for k, v in prof.sums.items()})
        parts.append(band_widths(y, q["u"], q["nu"], delta, **kw))
    keys = ["nu_centre", "rate_centre", "rate_ratio", "u_centre", "jump_bottom"]
    se, drift = {}, {}
    for k in keys:
        se[k], drift[k] = _spread([p[k] for p in parts])
    for k in ("participation", "above_fraction", "centroid"):
        vals = [p["sheared"][k] for p in parts]
        se[f"sheared.{k}"], drift[f"sheared.{k}"] = _spread(vals)
        whole["sheared"][f"{k}_groups_mean"] = float(np.nanmean(vals))
    for k in ("lo", "hi", "width", "nu", "rate_ratio"):
        se[f"plug.{k}"], drift[f"plug.{k}"] = _spread([(p["plug"] or {}).get(k, math.nan) for p in parts])
    whole["plug_groups"] = sum(p["plug"] is not None for p in parts)
    for side in ("bottom", "top", "band"):
        for d in DEFINITIONS:
            se[f"{side}.{d}"], drift[f"{side}.{d}"] = _spread([p[side][d] for p in parts])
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


def _spread(values):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) < 2:
        return math.nan, math.nan
    n = len(v) // 2
    return float(np.std(v, ddof=1) / math.sqrt(len(v))), float(v[-n:].mean() - v[:n].mean())


def series_se(x) -> tuple[float, float]:
    """Mean and standard error of a walls.dat time series, by the estimator of summary.json
    (dem.stats.estimate: blocking or the autocorrelation sum, whichever is larger)."""
    from dem.stats import estimate

    x = np.asarray(x, dtype=float)
    e = estimate(x[np.isfinite(x)])
    return e.mean, e.se


def _columns(path) -> dict | None:
    """A walls.dat or diag.dat table as {column name: values}; None if there is no such file."""
    from dem.runfolder import read_columns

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
    if col is None or not {"time", "gap", "ftop_x", "fbot_x", "ftop_y"} <= set(col):
        return out
    m = col["time"] > t0
    if m.sum() < 4:
        return out
    t = col["time"][m]
    sp = (col["fbot_x"][m] - col["ftop_x"][m]) / (2.0 * area)
    gp = col["gap"][m] - 1.0
    mid = 0.5 * (t[0] + t[-1])
    out["stress_ratio"], out["stress_ratio_se"] = series_se(sp)
    out["delta"], out["delta_se"] = series_se(gp)
    out.update(first_half=float(gp[t <= mid].mean()), second_half=float(gp[t > mid].mean()),
               sp_first_half=float(sp[t <= mid].mean()), sp_second_half=float(sp[t > mid].mean()),
               lift_rows=int(np.sum(col["ftop_y"][m] <= 0.0)), t_begin=float(t[0]), t_end=float(t[-1]))
    if dc is not None and "time" in dc and "max_overlap" in dc:
        k = dc["time"] > t0
        if k.any():
            out["max_overlap"] = float(dc["max_overlap"][k].max())
            if "clear_bottom" in dc and "clear_top" in dc:
                out["min_clearance"] = float(min(dc["clear_bottom"][k].min(), dc["clear_top"][k].min()))
    return out


# ---------------------------------------------------------------------- theory
def theory_bands(H, Us, *, psi, e, epsilon, nu_s, rate_fraction=RATE_FRACTION, smooth=SMOOTH,
                 centre=CENTRE) -> dict:
    """The theory at hold-up H for each U: the BB -> BE transition's numbers, and the four band
    definitions applied to the theory's own profile (two BE bands at U/2 and the bed of the split
    branch where it exists, else the BB solution)."""
    from theory import solve
    from theory.transition import transition

    Us = [float(u) for u in Us]
    mat = dict(psi=psi, e=e, epsilon=epsilon, nu_s=nu_s)
    tr = transition(H, np.asarray(Us), **mat)
    full = transition(H, **mat)                  # its own U grid (0.05 to 10): U_split, U_fill, U_ri
    rows = []
    for i, U in enumerate(Us):
        bb = solve("BB", U, H=H, **mat)
        be = solve("BE", U / 2, **mat)
        bed = float(tr.bed_thickness[i])
        row = {"U": U, "bb_stress_ratio": bb.stress_ratio if bb.converged else math.nan,
               "bb_delta": bb.thickness if bb.converged else math.nan,
               "bb_centre_nu": float(tr.bb_centre[i]),
               "be_band": be.thickness if be.converged else math.nan,
               "be_stress_ratio": be.stress_ratio if be.converged else math.nan,
               "bed": bed, "split": bool(be.converged and math.isfinite(bed) and bed >= 0
                                         and math.isfinite(tr.bb_centre[i]) and tr.bb_centre[i] > tr.nu_bed)}
        prof = composite_profile(be, bed, U) if row["split"] else (bb_profile(bb) if bb.converged else None)
        if prof is not None:
            yy, uu, nn, dd = prof
            row["profile"] = {"y": yy.tolist(), "u_over_U": (uu / U).tolist(), "nu": nn.tolist(), "delta": dd}
            try:
                w = band_widths(yy, uu, nn, dd, nu_bed=tr.nu_bed, rate_fraction=rate_fraction, smooth=smooth,
                                centre=min(centre, 0.49 * dd))
                row["definitions"] = dict(w["band"])
                row["definitions"].update({f"half_{k}": w["sheared"][k] / 2 for k in ("participation",
                                                                                         "above_fraction")})
                row["nu_centre"], row["rate_ratio"] = w["nu_centre"], w["rate_ratio"]
            except ParameterError:
                row["definitions"] = {}
        rows.append(row)
    return {"H": H, "U_split": full.U_split, "U_fill": full.U_fill, "U_ri": full.U_ri, "plateau": full.plateau,
            "nu_bed": tr.nu_bed, "rows": rows}


def composite_profile(be, bed, U, n=400):
    """The split BB flow: BE band (bumpy wall at 0, sheared at U/2), bed of thickness ``bed`` at
    U/2 and nu at the band's bed value, the mirrored band.  Returns y, u, nu, delta."""
    db = be.thickness
    s = np.linspace(0.0, db, n)
    p = be.profile(db - s)                 # BE: bed at y = 0, bumpy wall at y = db
    u_lo = U / 2 - p["u"]                  # bottom wall at rest, bed moving at U/2
    nu_lo = p["nu"]
    nu_bed = float(be.profile([0.0])["nu"][0])
    yb = np.linspace(db, db + bed, max(2, int(bed / 0.05)))[1:-1] if bed > 0 else np.empty(0)
    y = np.concatenate([s, yb, db + bed + s[1:]])
    u = np.concatenate([u_lo, np.full(len(yb), U / 2), U / 2 + p["u"][::-1][1:]])
    nu = np.concatenate([nu_lo, np.full(len(yb), nu_bed), nu_lo[::-1][1:]])
    return y, u, nu, 2 * db + bed


def bb_profile(bb, n=800):
    y = np.linspace(0.0, bb.thickness, n)
    p = bb.profile(y)
    return y, p["u"], p["nu"], bb.thickness


def slope(U, b, se=None) -> tuple[float, float]:
    """Least-squares slope of band thickness against the band velocity U/2, with its s.e."""
    x = np.asarray(U, dtype=float) / 2
    b = np.asarray(b, dtype=float)
    m = np.isfinite(x) & np.isfinite(b)
    x, b = x[m], b[m]
    if len(x) < 2:
        return math.nan, math.nan
    w = None
    if se is not None:
        s = np.asarray(se, dtype=float)[m]
        if np.all(np.isfinite(s) & (s > 0)):
            w = 1.0 / s
    if len(x) == 2:
        return float((b[1] - b[0]) / (x[1] - x[0])), math.nan
    coef, cov = np.polyfit(x, b, 1, w=w, cov="unscaled" if w is not None else True)
    return float(coef[0]), float(math.sqrt(cov[0, 0]))


# ---------------------------------------------------------------------- report
def _f(x, spec=".3f"):
    return "-" if x is None or not isinstance(x, (int, float)) or not math.isfinite(float(x)) else format(float(x), spec)


def _pm(x, se, spec=".3f"):
    return f"{_f(x, spec)} ± {_f(se, spec)}" if se is not None and math.isfinite(se) else _f(x, spec)


def analyse(runs, *, groups=GROUPS, bin_width=BIN_WIDTH, start=0.0, rate_fraction=RATE_FRACTION, smooth=SMOOTH,
            centre=CENTRE, cache_dir=None) -> dict:
    """Measure every run, solve the theory at each (H, material) for the runs' U, fit slopes."""
    if not runs:
        raise ParameterError("RUN_DIR", None, "give at least one finished BB run folder")
    meas = [measure_run(r, groups=groups, bin_width=bin_width, start=start, rate_fraction=rate_fraction,
                        smooth=smooth, centre=centre, cache_dir=cache_dir) for r in runs]
    meas.sort(key=lambda m: (m["H"], m["U"]))
    keys = {(m["H"], m["psi"], m["e"], m["epsilon"], m["nu_s"]) for m in meas}
    if len(keys) > 1:
        raise ParameterError("RUN_DIR", ", ".join(m["name"] for m in meas),
                             "must share H, psi and the material (one theory curve per call)")
    H, psi, e, eps, nus = keys.pop()
    Us = [m["U"] for m in meas]
    grid = sorted(set(np.round(np.geomspace(max(0.2, min(Us) / 2), max(4.0, 1.5 * max(Us)), 16), 6)) | set(Us))
    th = theory_bands(H, grid, psi=psi, e=e, epsilon=eps, nu_s=nus, rate_fraction=rate_fraction, smooth=smooth,
                      centre=centre)
    at = {r["U"]: r for r in th["rows"]}
    for m in meas:
        m["theory"] = {k: v for k, v in at[m["U"]].items() if k != "profile"}
    slopes = {}
    for d in DEFINITIONS:
        slopes[d] = slope(Us, [m["whole"]["band"][d] for m in meas], [m["se"][f"band.{d}"] for m in meas])
    for k in SHEARED:
        slopes[f"half_{k}"] = slope(Us, [m["whole"]["sheared"][k] / 2 for m in meas],
                                    [m["se"][f"sheared.{k}"] / 2 for m in meas])
        slopes[f"theory_half_{k}"] = slope(Us, [at[u].get("definitions", {}).get(f"half_{k}", math.nan) for u in Us])
    slopes["theory_be"] = slope(Us, [at[u]["be_band"] for u in Us])
    for d in DEFINITIONS:
        slopes[f"theory_{d}"] = slope(Us, [at[u].get("definitions", {}).get(d, math.nan) for u in Us])
    return {"runs": meas, "theory": th, "slopes": slopes, "paper_be_slopes": PAPER_BE_SLOPES,
            "settings": {"groups": groups, "bin_width": bin_width, "start": start, "rate_fraction": rate_fraction,
                         "smooth": smooth, "centre": centre, "u_fraction": U_FRACTION}}


def _in_regime(m) -> bool | None:
    """The dem regime rule (overlap below 1 % of d, no lift-off, not crystallised, steady state
    detected, no escape) with overlap, lift-off and escape taken over the measured window."""
    w, rg = m["window"], m["regime"]
    if "max_overlap" not in w:
        return None
    return bool(w["max_overlap"] <= OVERLAP_LIMIT and w.get("lift_rows", 1) == 0
                and w.get("min_clearance", 1.0) > 0 and not rg.get("crystallised")
                and rg.get("steady_detected") is not False)


def markdown(res) -> str:
    th = res["theory"]
    L = [f"# Band thickness of BB runs at H = {th['H']:g}", "",
         f"Theory (`theory.transition`): U_split = {th['U_split']:.4g} (BB centre reaches nu_bed = "
         f"{th['nu_bed']:.5g}), U_fill = {th['U_fill']:.4g} (bed vanishes), U_ri = {th['U_ri']:.4g} (bands 1 d; "
         f"plateau s/p = {th['plateau']:.4g}).", "",
         "## DEM (band: mean of the bottom and top band, or the one band where a wall moves with the plug; ± one standard error over time groups)", "",
         "| U | s/p | delta/d | sheared width, participation (groups mean) | sheared width above half max "
         "(groups mean) | shear centroid y/d | band integral | band u90 | band rate | band nu | nu centre | "
         "du/dy centre | centre / mean rate | bed? (rate, nu) | max overlap, window (production) | solid frac | "
         "lift rows, window (production) | steady (dem) | in regime, window (production) | t window | wall s |",
         "|" + "---|" * 21]
    for m in res["runs"]:
        w, se, rg = m["whole"], m["se"], m["regime"]
        L.append(f"| {m['U']:g} | {_pm(m['stress_ratio'], m['stress_ratio_se'], '.4f')} | "
                 f"{_pm(m['delta'], m['delta_se'], '.2f')} | "
                 + " | ".join(f"{_pm(w['sheared'][k], se[f'sheared.{k}'], '.2f')} "
                              f"({_f(w['sheared'][f'{k}_groups_mean'], '.2f')})" for k in SHEARED)
                 + f" | {_pm(w['sheared']['centroid'], se['sheared.centroid'], '.1f')} | "
                 + " | ".join(_pm(w["band"][d], se[f"band.{d}"], ".2f") for d in DEFINITIONS) + " | "
                 f"{_pm(w['nu_centre'], se['nu_centre'], '.4f')} | {_pm(w['rate_centre'], se['rate_centre'], '.4f')} | "
                 f"{_pm(w['rate_ratio'], se['rate_ratio'], '.2f')} | "
                 f"{'yes' if w['bed_by_rate'] else 'no'}, {'yes' if w['bed_by_nu'] else 'no'} | "
                 f"{_f(m['window'].get('max_overlap'), '.4f')} ({_f(rg.get('max_overlap'), '.4f')}) | "
                 f"{_f(rg.get('solid_fraction'), '.4f')} | "
                 f"{m['window'].get('lift_rows')} ({rg.get('top_wall_lift_rows')}) | {rg.get('steady_detected')} | "
                 f"{_in_regime(m)} ({rg.get('in_theory_regime')}) | "
                 f"{_f(m['window'].get('t_begin'), '.0f')}-{_f(m['window'].get('t_end'), '.0f')} | "
                 f"{_f(m['wall_time_s'], '.0f')} |")
    L += ["", "Each band by side (bottom / top); the plug (unsheared region of the rate definition: where it "
          "lies, its width, nu and shear rate over the mean rate; in how many time groups one was found); the "
          "share of the velocity difference taken by the bottom band; and drifts (mean of the last half of the "
          "time groups less the first half) and the gap in the first and second half:", "",
          "| U | integral bottom / top | u90 bottom / top | rate bottom / top | nu bottom / top | plug from - to | "
          "plug width | plug nu | plug / mean rate | plug in groups | bottom jump share | drift rate band (bottom) | "
          "drift nu centre | gap first / second half |", "|" + "---|" * 14]
    for m in res["runs"]:
        w, dr, gs, se = m["whole"], m["drift"], m["gap_drift"], m["se"]
        pl = w.get("plug") or {}
        L.append(f"| {m['U']:g} | " + " | ".join(f"{_f(w['bottom'][d], '.2f')} / {_f(w['top'][d], '.2f')}"
                                                  for d in DEFINITIONS)
                 + f" | {_f(pl.get('lo'), '.1f')} - {_f(pl.get('hi'), '.1f')} | "
                 f"{_pm(pl.get('width'), se.get('plug.width'), '.2f')} | {_pm(pl.get('nu'), se.get('plug.nu'), '.4f')} | "
                 f"{_pm(pl.get('rate_ratio'), se.get('plug.rate_ratio'), '.3f')} | {w.get('plug_groups')}/{m['groups']} | "
                 f"{_pm(w['jump_bottom'], se['jump_bottom'], '.3f')} | {_f(dr['bottom.rate'], '+.2f')} | "
                 f"{_f(dr['nu_centre'], '+.4f')} | "
                 f"{_f(gs.get('first_half'), '.2f')} / {_f(gs.get('second_half'), '.2f')} |")
    L += ["", "Production before the measured window (left out): dem's steady-state time, the range of "
          "delta/d and the largest overlap (and when):", "",
          "| U | t_steady (dem) | window from | delta/d range before | max overlap before (at t) |",
          "|---|---|---|---|---|"]
    for m in res["runs"]:
        b = m.get("before_window") or {}
        L.append(f"| {m['U']:g} | {_f(b.get('t_steady'), '.1f')} | {_f(m.get('start'), '.1f')} | "
                 f"{_f(b.get('gap_min'), '.2f')} - {_f(b.get('gap_max'), '.2f')} | "
                 f"{_f(b.get('max_overlap'), '.4f')} ({_f(b.get('max_overlap_time'), '.1f')}) |")
    L += ["", "## Theory at the same U", "",
          "| U | branch | s/p (split) | s/p BB | delta/d BB | BE band at U/2 | bed | half sheared width, "
          "participation | half sheared width above half max | band integral | "
          "band u90 | band rate | band nu | nu centre | centre / mean rate |", "|" + "---|" * 15]
    for m in res["runs"]:
        t = m["theory"]
        dfs = t.get("definitions", {})
        L.append(f"| {m['U']:g} | {'bed + 2 BE bands' if t['split'] else 'BB'} | "
                 f"{_f(t['be_stress_ratio'] if t['split'] else math.nan, '.4f')} | {_f(t['bb_stress_ratio'], '.4f')} | "
                 f"{_f(t['bb_delta'], '.2f')} | {_f(t['be_band'], '.3f')} | {_f(t['bed'], '.2f')} | "
                 + " | ".join(_f(dfs.get(d), ".2f") for d in ("half_participation", "half_above_fraction")
                              + DEFINITIONS)
                 + f" | {_f(t.get('nu_centre'), '.4f')} | {_f(t.get('rate_ratio'), '.3f')} |")
    s = res["slopes"]
    L += ["", "## Slopes d(band/d)/d(U_band), U_band = U/2 (least squares over the runs)", "",
          "| | half sheared width, participation | half sheared width above half max | integral | u90 | rate | "
          "nu |", "|---|---|---|---|---|---|---|",
          "| DEM | " + " | ".join(_pm(*s[d], ".2f") for d in ("half_participation", "half_above_fraction")
                                  + DEFINITIONS) + " |",
          "| theory, same definition | " + " | ".join(_f(s[f"theory_{d}"][0], ".2f") for d in
                                                      ("half_participation", "half_above_fraction") + DEFINITIONS)
          + " |",
          "", f"Theory BE band at U/2 (its own delta): slope {_f(s['theory_be'][0], '.2f')}; the paper states "
          f"{PAPER_BE_SLOPES[0]:g} to {PAPER_BE_SLOPES[1]:g} for BE bands (Sec. III, Fig. 3b).", ""]
    st = res["settings"]
    L += [f"Definitions (comparison/bands.py): rate = distance from the wall to where du/dy (over "
          f"{st['smooth']:g} d) first falls below {st['rate_fraction']:g} of its wall value ('-': the wall moves "
          f"with the plug); integral = 2 int_0^(y_p) (u_p - u)/(u_p - u_w) dy, u_p the plug's mean velocity, "
          f"y_p its middle; u90 = distance to {100 * st['u_fraction']:g} % of the velocity jump wall -> plug, "
          f"over {st['u_fraction']:g} ('-': the wall moves with the plug); nu = distance to the widest region "
          f"where nu (mean over {st['smooth']:g} d) >= nu_bed. Centre: |y - delta/2| <= {st['centre']:g} d. "
          f"A uniformly sheared gap gives delta/2 by each. Standard errors over {st['groups']} time groups of "
          f"production"
          + (f" from t = {st['start']:g} on (or the start of production, if later)" if st["start"] else "")
          + ".", ""]
    return "\n".join(L)


def plot(res, path_bands: Path, path_profiles: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    th = res["theory"]
    rows = [r for r in th["rows"]]
    Ug = np.array([r["U"] for r in rows])
    runs = res["runs"]
    U = np.array([m["U"] for m in runs])
    # one message per panel; every legend below its panel, clear of the data
    fig = plt.figure(figsize=(13, 9.5))
    gs = fig.add_gridspec(2, 3, height_ratios=(1.15, 1))
    top_gs = gs[0, :].subgridspec(1, 2, wspace=0.18)
    a, b = fig.add_subplot(top_gs[0, 0]), fig.add_subplot(top_gs[0, 1])
    ax = {"sp": fig.add_subplot(gs[1, 0]), "nu": fig.add_subplot(gs[1, 1]), "rate": fig.add_subplot(gs[1, 2])}
    split = np.array([r["split"] for r in rows])
    marks = {"integral": "o", "u90": "s", "rate": "^", "nu": "v"}
    top = 1.15 * max(max(m["delta"] for m in runs) / 2, 1.0)
    for k, d in enumerate(DEFINITIONS):
        a.errorbar(U * (1 + 0.02 * (k - 1.5)), [m["whole"]["band"][d] for m in runs],
                   yerr=[m["se"][f"band.{d}"] for m in runs], fmt=marks[d], color=f"C{k}", capsize=3,
                   label=f"band: {d}")
    for k, key in enumerate(SHEARED):
        a.errorbar(U * (1 + 0.02 * (k + 2.5)), [m["whole"]["sheared"][key] / 2 for m in runs],
                   yerr=[m["se"][f"sheared.{key}"] / 2 for m in runs], fmt="D" if k == 0 else "P", color=f"C{k + 4}",
                   capsize=3, label=f"half sheared width ({key.replace('_', ' ')})")
    a.plot(U, [m["delta"] / 2 for m in runs], "kx", ms=8, label="DEM half gap")
    a.plot(Ug, [r["bb_delta"] / 2 for r in rows], "k--", lw=1, label="theory BB half gap")
    a.set_ylim(0, top)
    a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a.set_ylabel("band thickness / d (each wall)")
    a.set_title(f"DEM, BB H = {th['H']:g}: each wall's band by definition, against half the gap", fontsize=9)
    a.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)
    # the theory: a bed and two BE bands (the six definitions of its split profile as one range)
    defs = [[r.get("definitions", {}).get(d, np.nan) if r["split"] else np.nan for r in rows] for d in DEFINITIONS]
    defs += [[r.get("definitions", {}).get(f"half_{key}", np.nan) if r["split"] else np.nan for r in rows]
             for key in SHEARED]
    defs = np.array(defs, dtype=float)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        lo, hi = np.nanmin(defs, axis=0), np.nanmax(defs, axis=0)
    b.fill_between(Ug, lo, hi, color="0.8", label="theory split profile: range of the six definitions")
    b.plot(Ug[split], [r["be_band"] for r in rows if r["split"]], "k-", lw=2, label="theory BE band at U/2")
    b.plot(Ug, [r["bb_delta"] / 2 for r in rows], "k--", lw=1, label="theory BB half gap")
    for sl, ls in zip(PAPER_BE_SLOPES, ("-.", (0, (5, 2, 1, 2, 1, 2)))):
        b.plot(Ug, np.minimum(sl * Ug / 2, 10 * top), linestyle=ls, color="0.5", lw=1, label=f"paper: slope {sl:g} in U/2")
    b.axvline(th["U_split"], color="0.7", lw=0.8)
    b.text(th["U_split"], 0.02 * top, " U_split", fontsize=7, color="0.5")
    b.set_ylim(0, top)
    b.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    b.set_title("theory: a central bed and two BE bands (where U < U_split)", fontsize=9)
    b.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)

    def below(axis):
        axis.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.17), frameon=False)

    a = ax["sp"]
    a.errorbar(U, [m["stress_ratio"] for m in runs], yerr=[m["stress_ratio_se"] or 0 for m in runs], fmt="o",
               color="C0", capsize=3, label="DEM")
    a.plot(Ug, [r["be_stress_ratio"] if r["split"] else np.nan for r in rows], "k-", label="theory, bed + 2 BE bands")
    a.plot(Ug, [r["bb_stress_ratio"] for r in rows], "k--", label="theory BB (no bed)")
    a.axhline(th["plateau"], color="0.6", ls=":", label="theory rate-independent plateau")
    a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a.set_title("s/p: the DEM against the theory's two branches", fontsize=9)
    below(a)
    a = ax["nu"]
    a.errorbar(U, [m["whole"]["nu_centre"] for m in runs], yerr=[m["se"]["nu_centre"] for m in runs], fmt="o",
               color="C0", capsize=3, label="DEM centre")
    a.plot(Ug, [r["bb_centre_nu"] for r in rows], "k--", label="theory BB centre")
    a.axhline(th["nu_bed"], color="C3", ls=":", label="nu_bed = 0.99 nu_s")
    a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a.set_title(r"$\nu$ at the centre, against the bed's", fontsize=9)
    below(a)
    a = ax["rate"]
    a.errorbar(U, [m["whole"]["rate_ratio"] for m in runs], yerr=[m["se"]["rate_ratio"] for m in runs], fmt="o",
               color="C0", capsize=3, label="DEM")
    a.plot(Ug, [r.get("rate_ratio", np.nan) for r in rows], "k-", label="theory (its branch)")
    a.axhline(BED_RATE_FRACTION, color="C3", ls=":", label="bed criterion of gather")
    a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a.set_title("centre shear rate / mean rate (a bed: about 0)", fontsize=9)
    below(a)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.14, top=0.96, hspace=0.62, wspace=0.25)
    fig.savefig(path_bands, dpi=90)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.5), sharey=True)
    at = {r["U"]: r for r in rows}
    for k, m in enumerate(runs):
        p = m["profile"]
        y = np.asarray(p["y"]) / m["delta"]
        a1.plot(p["u_over_U"], y, ".", ms=2, color=f"C{k}", label=f"DEM U = {m['U']:g}")
        a2.plot(p["nu"], y, "-", lw=0.7, color=f"C{k}", label=f"DEM U = {m['U']:g}")
        tp = at[m["U"]].get("profile")
        if tp:
            yt = np.asarray(tp["y"]) / tp["delta"]
            a1.plot(tp["u_over_U"], yt, "--", color=f"C{k}", lw=1)
            a2.plot(tp["nu"], yt, "--", color=f"C{k}", lw=1)
    a2.axvline(th["nu_bed"], color="0.5", ls=":", lw=1)
    a1.set_xlabel("u/U")
    a1.set_ylabel(r"$y/\delta$")
    a2.set_xlabel(r"$\nu$")
    a2.set_xlim(0.3, 0.7)
    a1.set_ylim(-0.05, 1.05)
    a1.legend(fontsize=7, title="dashed: theory (bed + 2 BE bands where split, else BB)", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path_profiles, dpi=90)
    plt.close(fig)


def to_json(res) -> str:
    from .compare import to_json as tj

    return tj(res)


# ---------------------------------------------------------------------- command line
def register(subparsers) -> None:
    from .cli import _pos_int, _positive

    p = subparsers.add_parser("bands", help="band thickness of BB runs (central bed or not) against U, "
                              "beside the theory's BE bands and the paper's slopes")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished dem run folders (same H and material)")
    p.add_argument("--out", default="out/bands", help="folder for bands.md, bands.json, bands.png, "
                   "bands-profiles.png (default out/bands)")
    p.add_argument("--groups", type=_pos_int("--groups"), default=GROUPS,
                   help=f"time groups of production for the standard errors (default {GROUPS})")
    p.add_argument("--bin-width", dest="bin_width", type=_positive("--bin-width"), default=BIN_WIDTH,
                   help=f"slab width in d (default {BIN_WIDTH:g})")
    p.add_argument("--start", type=float, default=0.0,
                   help="measure from this time on (or the start of production, if later; default 0)")
    p.add_argument("--rate-fraction", dest="rate_fraction", type=float, default=RATE_FRACTION,
                   help=f"bed where du/dy is below this fraction of its wall value (default {RATE_FRACTION:g})")
    p.add_argument("--smooth", type=_positive("--smooth"), default=SMOOTH,
                   help=f"window of the shear rate and the nu running mean, d (default {SMOOTH:g})")
    p.add_argument("--centre", type=_positive("--centre"), default=CENTRE,
                   help=f"half-width of the central window, d (default {CENTRE:g})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_bands)


def cmd_bands(args) -> int:
    if args.groups < 2:
        raise ParameterError("--groups", args.groups, "must be an integer >= 2")
    if not (math.isfinite(args.start) and args.start >= 0):
        raise ParameterError("--start", args.start, "must be a finite time >= 0")
    if not (0 < args.rate_fraction < 1):
        raise ParameterError("--rate-fraction", args.rate_fraction, "must lie in (0, 1)")
    from dem.runfolder import RunFolder

    folders = [RunFolder.open(r) for r in args.runs]       # refuse unfinished runs before any work
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = analyse(folders, groups=args.groups, bin_width=args.bin_width, start=args.start,
                  rate_fraction=args.rate_fraction, smooth=args.smooth, centre=args.centre, cache_dir=out)
    md = markdown(res)
    (out / "bands.md").write_text(md)
    (out / "bands.json").write_text(to_json(res) + "\n")
    plot(res, out / "bands.png", out / "bands-profiles.png")
    files = [str(out / n) for n in ("bands.md", "bands.json", "bands.png", "bands-profiles.png")]
    if args.json:
        print(json.dumps({"files": files, **json.loads(to_json(res))}))
    else:
        print(md)
        print("wrote " + ", ".join(files))
    return 0
