"""The paper's curves (Figs. 2-6) and every quantitative claim of its text, checked.

:func:`paper_curves` computes the curves; :func:`claims` turns them into a table of
(claim, what this implementation computes, verdict, and, where a claim fails, what it would
take).  Nothing here tunes the model: the explorations of what it would take change one
parameter at a time, away from the paper's stated values, and say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from theory.model import PAPER_BE_SLOPES, Model
from theory.solver import Solution, _continue, make_problem, sweep
from theory.transition import Transition, transition

PI = math.pi
#: The curves of Figs. 2-4: label -> (case, parameters).
CURVES = {
    "EE": ("EE", {}),
    "BE psi=pi/4 mu=0.5": ("BE", {"psi": PI / 4}),
    "BE psi=pi/6 mu=0.5": ("BE", {"psi": PI / 6}),
    "BE psi=pi/6 mu=0.1": ("BE", {"psi": PI / 6, "epsilon": 0.59, "nu_s": 0.613}),
    "BB H=10": ("BB", {"H": 10.0}),
    "BB H=50": ("BB", {"H": 50.0}),
    "BB H=5": ("BB", {"H": 5.0}),
}
U_RANGE = (0.1, 3.0)
FIG5_U = (0.5, 9.5)


@dataclass
class Curve:
    label: str
    case: str
    params: dict
    solutions: list

    @property
    def U(self):
        return np.array([s.U for s in self.solutions])

    @property
    def ok(self):
        return np.array([s.converged for s in self.solutions])

    @property
    def stress_ratio(self):
        return np.array([s.stress_ratio if s.converged else math.nan for s in self.solutions])

    @property
    def thickness(self):
        return np.array([s.thickness if s.converged else math.nan for s in self.solutions])

    def yield_ratio(self) -> float:
        return Model(epsilon=self.params.get("epsilon", 0.53), nu_s=self.params.get("nu_s", 0.587)).yield_stress_ratio()


@dataclass
class PaperData:
    curves: dict
    fig5: dict
    fig6: Transition
    extra: dict = field(default_factory=dict)


def paper_curves(n_points: int = 30, U_range=U_RANGE, tol: float = 1e-10) -> PaperData:
    U = np.linspace(*U_range, n_points)
    curves = {label: Curve(label, case, kw, sweep(case, U, tol=tol, **kw)) for label, (case, kw) in CURVES.items()}
    fig5 = {u: s for u, s in zip(FIG5_U, sweep("BB", list(FIG5_U), H=10.0, tol=tol))}
    return PaperData(curves=curves, fig5=fig5, fig6=transition(10.0, tol=tol))


# ---------------------------------------------------------------------- claim helpers
def _slope(U, y):
    ok = np.isfinite(y)
    p = np.polyfit(U[ok], y[ok], 1)
    resid = y[ok] - np.polyval(p, U[ok])
    r2 = 1 - np.sum(resid**2) / np.sum((y[ok] - y[ok].mean()) ** 2)
    return float(p[0]), float(r2)


def _trend(r):
    """'weakening', 'strengthening' or 'non-monotonic (...)' for a stress-ratio curve."""
    d = np.diff(r[np.isfinite(r)])
    if np.all(d < 0):
        return "weakening"
    if np.all(d > 0):
        return "strengthening"
    return "non-monotonic"


def _asymptote(case, params, U=(30.0, 60.0, 100.0)):
    sols = sweep(case, list(U), **params)
    return [s.stress_ratio for s in sols], sols[-1]


def _core_nu(sol: Solution) -> float:
    return float(sol.interpolate(sol.nu, 0.5 * sol.thickness)[0])


def _slope_for_bed(case, bed_fraction, U, params):
    """delta-U slope when the bed sits at bed_fraction * nu_s (continuation from 0.99)."""
    m = Model(epsilon=params.get("epsilon", 0.53), nu_s=params.get("nu_s", 0.587))
    out = []
    for u in U:
        prob = make_problem(case, float(u), m, params.get("psi"), None)
        path = list(np.linspace(0.99, bed_fraction, 8)) if bed_fraction > 0.99 else [0.99]
        sol = _continue(prob, case, {}, path, 1e-10, 384, attr="bed_fraction")[-1]
        out.append(sol.thickness if sol.converged else math.nan)
    return _slope(np.asarray(U), np.asarray(out))[0], out


def _with_bed(curve: Curve, bed_fraction: float, U) -> list[float]:
    """s/p of a curve's case at a few U with the bed moved to bed_fraction * nu_s."""
    m = Model(epsilon=curve.params.get("epsilon", 0.53), nu_s=curve.params.get("nu_s", 0.587))
    out = []
    for u in U:
        prob = make_problem(curve.case, float(u), m, curve.params.get("psi"), curve.params.get("H"))
        sol = _continue(prob, curve.case, {}, list(np.linspace(0.99, bed_fraction, 10)), 1e-10, 384,
                        attr="bed_fraction")[-1]
        out.append(sol.stress_ratio if sol.converged else math.nan)
    return out


def _bed_fraction_for_slope(case, target, params):
    import scipy.optimize
    U = np.linspace(1.0, 3.0, 3)

    def f(logx):  # bed_fraction = 1 - 10^logx
        s, _ = _slope_for_bed(case, 1 - 10**logx, U, params)
        return s - target

    lo, hi = math.log10(0.01), math.log10(1e-6)
    try:
        logx = scipy.optimize.brentq(f, lo, hi, xtol=1e-3)
    except ValueError:
        return math.nan
    return 1 - 10**logx


def _flux_fraction(sol: Solution) -> float:
    """Energy fed by the two bumpy walls over the work of the shear stress in the interior."""
    prod = sol.stress_ratio * (sol.U - sol.slip_bottom - sol.slip_top)
    return float((sol.Q[0] - sol.Q[-1]) / prod)


# ---------------------------------------------------------------------- the claims
def claims(data: PaperData, explore: bool = True) -> list[dict]:
    """Every quantitative claim of the text with the computed value and a verdict."""
    C = data.curves
    rows = []

    def add(cid, where, claim, computed, holds, note="", partly=False):
        verdict = "holds" if holds else ("partly" if partly else "fails")
        rows.append({"id": cid, "where": where, "claim": claim, "computed": computed, "verdict": verdict,
                     "note": note})

    yield_05 = Model().yield_stress_ratio()
    yield_01 = Model(epsilon=0.59, nu_s=0.613).yield_stress_ratio()
    ee = C["EE"]
    U = ee.U
    # --- EE
    add("EE-weakening", "Sec. III, Fig. 2a", "EE: the stress ratio decreases with increasing velocity",
        f"s/p from {ee.stress_ratio[0]:.4f} (U = {U[0]:g}) to {ee.stress_ratio[-1]:.4f} (U = {U[-1]:g}); {_trend(ee.stress_ratio)}",
        _trend(ee.stress_ratio) == "weakening")
    asym, far = _asymptote("EE", {})
    nu_core = _core_nu(far)
    note = (f"the large-U asymptote is simple shear at the core volume fraction nu_core = {nu_core:.4f} "
            f"(s/p_ss(nu_core) = {float(Model().simple_shear(nu_core)[0]):.5f}), not at nu_s; the core is set by "
            f"the erodible boundary layers, which do not depend on U")
    add("EE-asymptote", "Sec. III, Fig. 2a", "EE: s/p asymptotically approaches the yield stress ratio of simple shear",
        f"s/p = {asym[0]:.5f}, {asym[1]:.5f}, {asym[2]:.5f} at U = 30, 60, 100; yield ratio {yield_05:.5f}",
        abs(asym[-1] - yield_05) < 0.02 * yield_05, note)
    slope, r2 = _slope(U, ee.thickness)
    bound = 1.0 / float(Model().simple_shear(Model().nu_bed)[1])
    note = (f"a band entirely at the bed fraction 0.99 nu_s would have slope 1/I_ss(nu_bed) = {bound:.2f}, "
            f"and nu <= nu_bed in the band, so no EE band of this theory reaches 30 with the stated bed")
    if explore:
        bf = _bed_fraction_for_slope("EE", 30.0, {})
        data.extra["EE bed fraction for slope 30"] = bf
        if math.isfinite(bf):
            prob = make_problem("EE", 3.0, Model(), None, None)
            at3 = _continue(prob, "EE", {}, list(np.linspace(0.99, bf, 10)), 1e-10, 384, attr="bed_fraction")[-1]
            note += (f"; slope 30 needs the bed at {bf:.5f} nu_s instead of 0.99 nu_s, and with that bed "
                     f"s/p = {at3.stress_ratio:.4f} at U = 3, {100 * (at3.stress_ratio / yield_05 - 1):.1f}% above "
                     f"the yield ratio: the paper's Fig. 2 is consistent with a bed much closer to nu_s")
    add("EE-slope", "Sec. III, Fig. 2b", "EE: delta/d increases linearly with U, slope about 30",
        f"slope {slope:.2f} (R^2 = {r2:.4f}) over U in [{U[0]:g}, {U[-1]:g}]", 25 <= slope <= 35 and r2 > 0.99, note)
    # --- BE
    for label, expect in (("BE psi=pi/4 mu=0.5", "weakening"), ("BE psi=pi/6 mu=0.5", "strengthening"),
                          ("BE psi=pi/6 mu=0.1", "weakening")):
        c = C[label]
        r, ok = c.stress_ratio, c.ok
        trend = _trend(r)
        i = int(np.nanargmin(r))
        overall = "weakening" if r[ok][-1] < r[ok][0] else "strengthening"
        detail = (f"s/p from {r[ok][0]:.4f} (U = {c.U[ok][0]:.3g}) to {r[ok][-1]:.4f} (U = {c.U[ok][-1]:.3g}), "
                  f"minimum {r[i]:.4f} at U = {c.U[i]:.3g}; {trend}, overall {overall}")
        lim = c.solutions[-1].limit
        note = f"no band below U_min = {lim['U_min']:.4g} (delta -> 0)" if lim else ""
        bf = data.extra.get("EE bed fraction for slope 30", math.nan)
        if explore and math.isfinite(bf):
            alt = _with_bed(c, bf, [0.3, 1.0, 3.0])
            note += (f"; with the bed at {bf:.5f} nu_s (the reading that reproduces Fig. 2) s/p = "
                     + ", ".join(f"{v:.4f}" for v in alt) + f" at U = 0.3, 1, 3 ({_trend(np.array(alt))})")
        add(f"{label}: {expect}", "Sec. III, Fig. 3a", f"{label}: velocity {expect}", detail,
            trend == expect, note, partly=(trend != expect and overall == expect))
    slopes = {label: _slope(C[label].U, C[label].thickness) for label in C if label.startswith("BE")}
    txt = "; ".join(f"{k[3:]}: {v[0]:.2f} (R^2 {v[1]:.3f})" for k, v in slopes.items())
    add("BE-slope", "Sec. III, Fig. 3b", "BE: delta/d increases linearly with U, slope between 30 and 45", txt,
        all(PAPER_BE_SLOPES[0] <= v[0] <= PAPER_BE_SLOPES[1] and v[1] > 0.99 for v in slopes.values()),
        "the same bound as EE applies: the band is no denser than its bed")
    far = {}
    for label in ("BE psi=pi/4 mu=0.5", "BE psi=pi/6 mu=0.5", "BE psi=pi/6 mu=0.1"):
        a, _ = _asymptote("BE", C[label].params)
        far[label] = a[-1]
    add("BE-asymptote", "Sec. III", "BE: s/p tends to the simple-shear value at large U, larger than the yield value",
        "; ".join(f"{k[3:]}: {v:.4f} (yield {yield_01 if 'mu=0.1' in k else yield_05:.4f})" for k, v in far.items()),
        all(v > (yield_01 if "mu=0.1" in k else yield_05) for k, v in far.items()))
    # --- BB
    bb = {H: C[f"BB H={H}"] for H in (5, 10, 50)}
    add("BB-strengthening", "Sec. III, Fig. 4a", "BB: the stress ratio always increases with U",
        "; ".join(f"H = {H}: {_trend(c.stress_ratio)}" for H, c in bb.items()),
        all(_trend(c.stress_ratio) == "strengthening" for c in bb.values()))
    low = {H: sweep("BB", [0.01], H=float(H))[0].stress_ratio for H in bb}
    add("BB-low-U", "Sec. III, Fig. 4a",
        "BB: at small U, s/p approaches a constant below the simple-shear yield ratio, increasing with H",
        "; ".join(f"H = {H}: {v:.5f}" for H, v in low.items()) + f"; yield {yield_05:.5f}",
        all(v < yield_05 for v in low.values()) and low[5] < low[10] < low[50],
        "H = 50 lies above the yield ratio" if low[50] >= yield_05 else "")
    rel = {H: (c.thickness[-1] / c.thickness[0] - 1) for H, c in bb.items()}
    add("BB-thickness-weak", "Sec. III, Fig. 4b", "BB: delta is only a weakly increasing function of U",
        "; ".join(f"H = {H}: +{100 * v:.1f}% over U in [{U[0]:g}, {U[-1]:g}]" for H, v in rel.items()),
        all(0 < v < 0.2 for v in rel.values()))
    add("BB-thickness-range", "Sec. III, Fig. 4b", "BB: delta from roughly 5 d at H = 5 to 45 d at H = 50",
        f"H = 5: {np.nanmin(bb[5].thickness):.2f}-{np.nanmax(bb[5].thickness):.2f}; "
        f"H = 50: {np.nanmin(bb[50].thickness):.2f}-{np.nanmax(bb[50].thickness):.2f}",
        abs(np.nanmean(bb[5].thickness) - 5) < 1 and abs(np.nanmean(bb[50].thickness) - 45) < 3)
    # Fig. 5
    a, b = data.fig5[FIG5_U[0]], data.fig5[FIG5_U[1]]
    def shape(sol):
        du = sol.derivative(sol.u)
        return np.ptp(sol.nu), np.ptp(np.sqrt(sol.T)) / np.sqrt(sol.T).max(), du[0] / float(sol.interpolate(du, 0.5 * sol.thickness)[0])
    sa, sb = shape(a), shape(b)
    add("Fig5-curvature", "Sec. III, Fig. 5",
        "BB H = 10: at U = 9.5 the T and nu profiles are much more curved than at U = 0.5, and u is S-shaped",
        f"nu range {sa[0]:.4f} -> {sb[0]:.4f}; T^1/2 range over its maximum {sa[1]:.3f} -> {sb[1]:.3f}; "
        f"u'(wall)/u'(centre) {sa[2]:.3f} -> {sb[2]:.3f}",
        sb[0] > 3 * sa[0] and sb[1] > 3 * sa[1] and sb[2] > 1.2 and sa[2] < 1.2,
        "near nu_s, T = 1/f1 varies strongly with nu, so T^1/2 and u' already vary by tens of per cent "
        "at U = 0.5, where nu is nearly uniform", partly=sb[0] > 3 * sa[0])
    # ranges stated in Sec. III
    I = {lab: np.array([s.inertial_parameter for s in c.solutions if s.converged]) for lab, c in C.items()}
    allI = np.concatenate(list(I.values()))
    frac = float(np.mean((allI >= 0.002) & (allI <= 0.2)))
    inside = {lab: float(np.mean((v >= 0.002) & (v <= 0.2))) for lab, v in I.items()}
    add("I-range", "Sec. III", "most results have an inertial parameter U/delta between 0.002 and 0.2",
        f"{100 * frac:.0f}% of the points of Figs. 2-4 (range {allI.min():.3g} to {allI.max():.3g})", frac > 0.5,
        "share inside, by curve: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in inside.items())
        + "; the EE and BE bands are about 6 times thinner than the paper's (see the slope claims), "
          "so their U/delta is about 6 times larger")
    lows = {lab: min(float(np.min(s.nu)) for s in c.solutions if s.converged) for lab, c in C.items()}
    numin = min(lows.values())
    add("nu>0.5", "Sec. II", "the volume fraction is larger than 0.5 everywhere", f"smallest nu in Figs. 2-4: {numin:.4f}",
        numin > 0.5, "below 0.5: " + ", ".join(f"{k} (down to {v:.3f})" for k, v in lows.items() if v <= 0.5))
    fr = {}
    for U in (0.1, 1.0):
        sols = _continue(make_problem("BB", U, Model(), PI / 4, 5.0), "BB", {}, [5.0, 10.0, 20.0, 50.0, 100.0],
                         1e-10, 384, attr="H")
        fr[U] = {s.params.get("H"): _flux_fraction(s) for s in sols if s.converged}
    txt = "; ".join(f"U = {U:g}: " + ", ".join(f"H = {H:g} {100 * v:.1f}%" for H, v in d.items()) for U, d in fr.items())
    add("BB-flux-10pc", "Sec. III",
        "BB: the boundary energy flux exceeds 10% of the interior production for H below 20", txt,
        all(v > 0.1 for d in fr.values() for H, v in d.items() if H < 20)
        and all(v < 0.1 for d in fr.values() for H, v in d.items() if H > 20),
        "flux = Q(0) - Q(delta), production = s (U - slips); the share levels off at large H instead of "
        "falling below 10%: at fixed U the total production s U does not grow with H, and neither does "
        "the flux through the wall layers")
    # Fig. 6
    t = data.fig6
    Uc, rc, reg = t.composite()
    ok = np.isfinite(rc)
    imin = int(np.nanargmin(rc))
    add("Fig6-minimum", "Sec. III, Fig. 6",
        "BB -> BE at H = 10: s/p against U is not monotone and has a minimum",
        f"minimum s/p {rc[imin]:.4f} at U = {Uc[imin]:.3g}; plateau {t.plateau:.4f} below U_ri = {t.U_ri:.3g}; "
        f"bed vanishes at U_fill = {t.U_fill:.3g}; BB centre reaches nu_bed at U_split = {t.U_split:.3g}",
        0 < imin < ok.sum() - 1, "; ".join(t.notes))
    return rows


def claims_markdown(rows: list[dict]) -> str:
    out = ["| claim | where | computed | verdict | note |", "| --- | --- | --- | --- | --- |"]
    for r in rows:
        out.append(f"| {r['claim']} | {r['where']} | {r['computed']} | **{r['verdict']}** | {r['note']} |")
    held = sum(r["verdict"] == "holds" for r in rows)
    out.append("")
    out.append(f"{held} of {len(rows)} claims hold.")
    return "\n".join(out) + "\n"
