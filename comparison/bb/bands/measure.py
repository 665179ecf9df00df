"""Band thickness in one velocity and volume-fraction profile: the four definitions, the sheared
width, the plug (the definitions are in the docstring of :mod:`comparison.bb.bands`); the slope of
band thickness against U/2 and the spread of time-group values."""

from __future__ import annotations

import math

import numpy as np

from theory.kit.errors import ParameterError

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
    y, u, nu = (np.asarray(a, dtype=float).ravel() for a in (y, u, nu))
    if not (len(y) == len(u) == len(nu)):
        raise ParameterError("profile", f"{len(y)}, {len(u)}, {len(nu)}", "y, u and nu must have the same length")
    m = np.isfinite(y) & np.isfinite(u) & np.isfinite(nu) & (y >= 0) & (y <= delta)
    if m.sum() < 8:
        raise ParameterError("profile", int(m.sum()), "needs at least 8 finite bins inside the gap [0, delta]")
    y, u, nu = y[m], u[m], nu[m]
    smooth = _number("smooth", smooth, 0, delta / 4, f"must lie in (0, delta/4) = (0, {delta / 4:.4g}) d")
    centre = _number("centre", centre, 0, delta / 2, f"must lie in (0, delta/2) = (0, {delta / 2:.4g}) d")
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


def spread(values):
    """Standard error of the mean of the finite values (their spread over sqrt(n)) and their drift
    (mean of the last half less the first half); nan, nan for fewer than two."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) < 2:
        return math.nan, math.nan
    n = len(v) // 2
    return float(np.std(v, ddof=1) / math.sqrt(len(v))), float(v[-n:].mean() - v[:n].mean())
