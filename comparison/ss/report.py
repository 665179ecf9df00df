"""calibration.md and calibration.png of a homogeneous (SS) calibration."""

from __future__ import annotations

import math

import numpy as np

from comparison.ss.fit import BAR_RELATIVE, BAR_Z, HOLDOUT_RELATIVE
from theory.kit.files import save_figure
from theory.simple_shear import at_inertial
from theory.uncertainty import CHI2_DROP


def _pm(v, s, digits=4):
    if s is None or not math.isfinite(s):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} ± {s:.2g}"


def _pct(x):
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:+.1f} %"


def _pct0(x):
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.2f} %"


def _z(x):
    return "-" if x is None or not math.isfinite(x) else f"{x:+.1f}"


def markdown(cal) -> str:
    f, v = cal.fit, cal.verdicts()
    m = f.model
    f2 = m.f2_form
    L = ["# Calibration of g0, f0 and f2 from homogeneous simple shear (SS)", ""]
    L.append(f"Material: e = {m.e:g}, epsilon = {m.epsilon:g}. {len(cal.runs)} runs fitted, "
             f"{len(cal.holdout)} held out, {len(cal.excluded)} excluded (regime flags).")
    L.append("")
    L.append("## Measured rheology")
    L.append("")
    L.append("| run | role | I | s/p | nu | T/(p/rho) | p/p_imposed | scene hash |")
    L.append("|---|---|---|---|---|---|---|---|")
    for role, group in (("fit", cal.runs), ("holdout", cal.holdout)):
        for r in group:
            val, se = r.values, r.se
            L.append(f"| {r.name} | {role} | {_pm(r.I, se['inertial_number'])} | "
                     f"{_pm(val['stress_ratio'], se['stress_ratio'])} | "
                     f"{_pm(val['volume_fraction'], se['volume_fraction'])} | {_pm(val['temperature'], se['temperature'])}"
                     f" | {_pm(val['pressure_measured'], se['pressure_measured'])} | {r.scene_hash[:12]} |")
    for x in cal.excluded:
        L.append(f"| {x['run']} | excluded | | | | | | regime: "
                 + ", ".join(f"{k}={x['regime'][k]}" for k in ("homogeneous_simple_shear", "in_theory_regime", "banded",
                                                                 "crystallised", "overlap_ok", "steady_detected")
                             if k in x["regime"]) + " |")
    L += ["", "## Which parameters the data demand", ""]
    held = ("each fitted run predicted by a refit without it, and the held-out runs by the fit"
            if cal.heldout_mode == "holdout" else "each fitted run predicted by a refit without it")
    if cal.free is not None:
        L.append(f"The set was given ({', '.join(cal.free) or 'the minimal set'} freed besides g0.nu_s and f0.coeff): "
                 "no selection. The table gives each further parameter freed on top of it.")
    else:
        L.append("Rule: start from the minimal set (g0.nu_s, f0.coeff; Table I's f2); each round free each candidate "
                 "set (a further f0 parameter, an f2 form's parameters, or both together) on top of the chosen set; "
                 "a candidate of k "
                 f"parameters passes when chi2 falls by more than {CHI2_DROP:g} for k = 1 (for k > 1 the point of the "
                 "same significance, in brackets) and the held-out error "
                 f"({held}: the RMS over runs of the relative errors of s/p and nu) does not rise; the passing "
                 "candidate of the most significant fall is kept; stop when none passes. f2.exponent makes f2 an "
                 "F2Power, f2.cutoff an F2Cutoff, f2.kinetic an F2Kinetic. chi2 always includes the measured f2 ratio.")
    L.append("")
    L.append("| round | parameters | values if freed | chi2 | fall of chi2 (needed) | held-out error | passes | kept |")
    L.append("|---|---|---|---|---|---|---|---|")
    for k, trials in enumerate(cal.rounds, 1):
        base = next((t.get("heldout_before") for t in trials if "heldout_before" in t), math.nan)
        L.append(f"| {k} | (chosen set) | | {trials[0].get('chi2_before', math.nan) if trials else math.nan:.4g} | | "
                 f"{_pct0(base)} | | |")
        for t in trials:
            if math.isfinite(t.get("chi2", math.nan)):
                vals = ", ".join(_pm(x, e) for x, e in zip(t["value"], t["se"]))
                L.append(f"| {k} | {t['parameter']} | {vals} | {t['chi2']:.4g} | {t['drop']:.3g} ({t['drop_needed']:.3g}) | "
                         f"{_pct0(t['heldout'])} | {'yes' if t['passes'] else 'no'} | {'yes' if t.get('kept') else ''} |")
            else:
                L.append(f"| {k} | {t['parameter']} | - | - | - | - | no ({t.get('note', '')}) | |")
    L += ["", "## Fitted parameters", ""]
    L.append(f"Forms: g0 {type(m.g0_form).__name__}, f0 {type(m.f0_form).__name__}, f2 {type(m.f2_form).__name__}.")
    L.append("")
    L.append("| parameter | paper | fitted | s.e. |")
    L.append("|---|---|---|---|")
    paper_vals = {"g0.nu_s": cal.paper.nu_s, "f2.scale": 1.0, "f2.exponent": 0.0, "f2.kinetic": 0.0}
    for n, x, s in zip(f.names, f.values, f.se):
        pv = paper_vals.get(n, getattr(cal.paper.f0_form, n[3:], math.nan) if n.startswith("f0.") else math.nan)
        L.append(f"| {n} | {pv:.5g} | {x:.5g} | {s:.2g} |")
    L.append("")
    L.append("Correlation of the parameters: " + "; ".join(
        f"{f.names[i]}–{f.names[j]} {f.correlation[i, j]:+.3f}" for i in range(len(f.names))
        for j in range(i + 1, len(f.names))) + ". (model.toml holds the covariance.)")
    L.append("")
    L.append(f"chi2 = {f.chi2:.4g} for {f.dof} degrees of freedom: chi2/dof = {f.chi2_reduced:.3g} "
             f"({f.status}; residuals of nu, ln g0, ln f0, ln f2-ratio per run, "
             "whitened with each run's propagated covariance). Standard errors are those of the runs' errors, "
             "not scaled by chi2/dof.")
    if f.dof > 0 and f.chi2_reduced > 1 + 3 * math.sqrt(2 / f.dof):
        L.append(f"**The forms do not fit the points within their errors** (chi2/dof {f.chi2_reduced:.3g} is more "
                 f"than 3 sigma above 1); scaled by sqrt(chi2/dof) the errors would be "
                 + ", ".join(f"{n} ± {s * math.sqrt(f.chi2_reduced):.2g}" for n, s in zip(f.names, f.se)) + ".")
    L += ["", "## The fit against the paper's forms", ""]
    L.append("RMS over runs of the relative errors theory/DEM - 1 at each run's I (\"both\": over the runs and the "
             "two quantities, the number compared).")
    L.append("")
    L.append("| runs | forms | s/p | nu | both |")
    L.append("|---|---|---|---|---|")
    held_label = "held out" if cal.heldout_mode == "holdout" else "leave-one-out"
    for k, label in (("fitted", "fitted"), ("heldout", held_label)):
        for who, name in (("paper", "paper's"), ("fit", "fitted")):
            x = cal.errors[who][k]
            L.append(f"| {label} | {name} | {_pct0(x['stress_ratio'])} | {_pct0(x['nu'])} | {_pct0(x['combined'])} |")
    cv = cal.errors.get("cross_validation")
    if cv:
        L.append(f"| all, out of sample (the selection's held-out error) | fitted | {_pct0(cv['stress_ratio'])} | "
                 f"{_pct0(cv['nu'])} | {_pct0(cv['combined'])} |")
    L.append("")
    L.append(("**model.toml holds the paper's forms**: " if cal.paper_kept else "model.toml holds the fitted forms: ")
             + cal.decision() + ".")
    L += ["", "### f2 measured against Table I's", ""]
    L.append("(f2/f1)/(a2/a1) = (a1/a2) (s/p) T^(1/2)/gamma_dot, independent of g0: 1 means Table I's f2.")
    L.append("")
    L.append(f"The fitted f2 form's ratio r is at each run's volume fraction under the fitted forms ({f2!r}).")
    L.append("")
    L.append("| run | nu | f2 ratio measured | r of the fitted form |")
    L.append("|---|---|---|---|")
    nu_best = cal.fit_nu
    for r, nu, x, s, nb in zip(cal.all_runs, cal.points.nu, cal.points.f2_ratio, cal.points.f2_ratio_se, nu_best):
        with np.errstate(all="ignore"):
            rf = float(m.f2_ratio(np.array([nb]))[0][0]) if math.isfinite(nb) else math.nan
        L.append(f"| {r.name} | {nu:.4f} | {_pm(x, s)} | {rf:.4g} |")
    L += ["", "## The theory against the runs: the paper's forms and the fitted ones", ""]
    L.append("Relative distance theory/DEM - 1 at each run's I, and in DEM standard errors (z), of s/p, nu and the "
             "temperature T; the bar column judges the model written to model.toml ("
             + ("the paper's forms" if cal.paper_kept else "the fitted forms") + ").")
    L.append("")
    L.append("| run | role | I | s/p paper | s/p fitted | z fitted | nu paper | nu fitted | z fitted | "
             "T paper | T fitted | theory s.e. (s/p, nu) | bar |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    n = len(cal.runs)
    for i, (b, a) in enumerate(zip(cal.before, cal.after)):
        role = "fit" if i < n else "holdout"
        ok = v["fitted_within_bar"][i] if i < n else v["holdout_within_3pct"][i - n]
        se_s, se_n = cal.after_se["stress_ratio"][i], cal.after_se["nu"][i]
        L.append(f"| {a['run']} | {role} | {a['I']:.4g} | {_pct(b['stress_ratio']['relative'])} | "
                 f"{_pct(a['stress_ratio']['relative'])} | {_z(a['stress_ratio']['z'])} | "
                 f"{_pct(b['nu']['relative'])} | {_pct(a['nu']['relative'])} | {_z(a['nu']['z'])} | "
                 f"{_pct(b['temperature']['relative'])} | {_pct(a['temperature']['relative'])} | "
                 f"{se_s:.2g}, {se_n:.2g} | {'pass' if ok else 'miss'} |")
    L.append("")
    L.append("The DEM's values: " + "; ".join(
        f"{a['run']}: s/p {_pm(a['stress_ratio']['dem'], a['stress_ratio']['dem_se'])}, nu "
        f"{_pm(a['nu']['dem'], a['nu']['dem_se'])}, T {_pm(a['temperature']['dem'], a['temperature']['dem_se'])}"
        for a in cal.after) + ".")
    L += ["", "## Verdict", ""]
    L.append(f"Bar: s/p and nu within {100 * BAR_RELATIVE:g} % or {BAR_Z:g} DEM standard errors at every "
             f"fitted I; held-out I within {100 * HOLDOUT_RELATIVE:g} %.")
    L.append("")
    L.append(f"- **{'Met' if v['met'] else 'Not met'}.** Fitted runs within the bar: "
             f"{sum(v['fitted_within_bar'])} of {n}; held out within 3 %: {sum(v['holdout_within_3pct'])} of "
             f"{len(cal.holdout)}.")
    if v["I_ranges_within_bar"]:
        L.append("- The forms hold (fitted runs) for I in " + ", ".join(
            f"[{a:.3g}, {b:.3g}]" for a, b in v["I_ranges_within_bar"]) + ".")
    for x in v["misses"]:
        z, sh = x["z"], x["shares"]
        q = "s/p" if x["quantity"] == "stress_ratio" else "nu"
        part = ", ".join(f"{k} {100 * sh['stress_ratio'][k]:+.1f} %" for k in ("g0", "f0", "f2"))
        part_nu = ", ".join(f"{k} {sh['nu'][k]:+.4f}" for k in ("g0", "f0", "f2"))
        L.append(f"- Miss at I = {x['I']:.3g} ({x['run']}), worst in {q} ({_pct(x['miss'])}): **{x['cause']}**. "
                 f"First-order shares of the written forms' differences from the measured functions, in ln(s/p): {part}; "
                 f"in nu: {part_nu}. Measured against written form, in standard errors: g0 {z['g0']:+.1f}, "
                 f"f0 {z['f0']:+.1f}, f2 {z['f2']:+.1f}.")
    if cal.bb_rows:
        L += ["", "## Wall-bounded runs (BB: weaker data, not fitted)", ""]
        L.append("| run | quantity | DEM | theory before | theory after | distance before | distance after |")
        L.append("|---|---|---|---|---|---|---|")
        for row in cal.bb_rows:
            L.append(f"| {row['run']} | {row['quantity']} | {row['dem']:.4g} | {row['theory_before']:.4g} | "
                     f"{row['theory_after']:.4g} | {_pct(row['before'])} | {_pct(row['after'])} |")
    L.append("")
    return "\n".join(L)


def figure(cal, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker


    fig, ax = plt.subplots(2, 3, figsize=(13, 7.5))
    runs = cal.all_runs
    n = len(cal.runs)
    I = np.array([r.I for r in runs])
    Ise = np.array([r.se["inertial_number"] for r in runs])
    grid = np.geomspace(max(I.min() / 2, 1e-4), I.max() * 2, 80)
    curves = {}
    for label, model, style in (("paper's forms", cal.paper, "--C2"), ("fitted forms", cal.fit.model, "-C3")):
        try:
            curves[label] = (at_inertial(grid, model), style)
        except Exception:  # noqa: BLE001 - a model that does not reach every I of the grid
            curves[label] = None
    for k, (q, key, lab) in enumerate((("stress_ratio", "stress_ratio", r"$\mu = s/p$"),
                                        ("volume_fraction", "nu", r"$\nu$"))):
        a = ax[0, k]
        y = np.array([r.values[q] for r in runs])
        ye = np.array([r.se[q] for r in runs])
        a.errorbar(I[:n], y[:n], xerr=Ise[:n], yerr=ye[:n], fmt="o", ms=4, capsize=2, label="DEM SS (fitted)")
        if len(runs) > n:
            a.errorbar(I[n:], y[n:], xerr=Ise[n:], yerr=ye[n:], fmt="s", mfc="none", ms=5, capsize=2,
                       label="DEM SS (held out)")
        for label, c in curves.items():
            if c is not None:
                a.plot(grid, c[0][key], c[1], label=label)
        a.set_xscale("log")
        a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())   # a decade or less: no crowded labels
        a.set_xlabel("I")
        a.set_ylabel(lab)
        a.legend(fontsize=7)
    P = cal.points
    lo = max(0.4, float(np.nanmin(P.nu)) - 0.02)

    def grid_of(m):  # each form up to just below its own nu_s
        x = lo + (m.nu_s - lo) * (1 - np.geomspace(1, 1e-4, 200))
        return x[x < m.nu_s]

    panels = (("g0", P.g0, P.g0_se, lambda m: m.g0(grid_of(m))), ("f2", P.f2, P.f2_se, lambda m: m.f2(grid_of(m))),
              ("f0", P.f0, P.f0_se, lambda m: m.f0(grid_of(m))))
    for k, (name, y, ye, form) in enumerate(panels):
        a = ax[1, k]
        a.errorbar(P.nu[:n], y[:n], xerr=P.nu_se[:n], yerr=ye[:n], fmt="o", ms=4, capsize=2, label="DEM SS")
        if len(runs) > n:
            a.errorbar(P.nu[n:], y[n:], xerr=P.nu_se[n:], yerr=ye[n:], fmt="s", mfc="none", ms=5, capsize=2,
                       label="held out")
        a.plot(grid_of(cal.paper), form(cal.paper), "--C2", label="paper's form")
        a.plot(grid_of(cal.fit.model), form(cal.fit.model), "-C3", label="fitted form")
        a.set_yscale("log")
        a.set_xlabel(r"$\nu$")
        a.set_ylabel(name)
        a.legend(fontsize=7)
    a = ax[0, 2]
    a.errorbar(P.nu[:n], P.f2_ratio[:n], xerr=P.nu_se[:n], yerr=P.f2_ratio_se[:n], fmt="o", ms=4, capsize=2,
               label="DEM SS")
    if len(runs) > n:
        a.errorbar(P.nu[n:], P.f2_ratio[n:], xerr=P.nu_se[n:], yerr=P.f2_ratio_se[n:], fmt="s", mfc="none", ms=5,
                   capsize=2, label="held out")
    a.axhline(1.0, ls="--", color="C2", label="Table I")
    fm = cal.fit.model
    if fm.f2_form != type(fm.f2_form)():
        x = grid_of(fm)
        with np.errstate(all="ignore"):
            a.plot(x, fm.f2_ratio(x)[0], "-C3", label=f"fitted {type(fm.f2_form).__name__}")
        a.set_ylim(0.5 * min(1.0, float(np.nanmin(P.f2_ratio))), 1.5 * max(1.0, float(np.nanmax(P.f2_ratio))))
    a.set_xlabel(r"$\nu$")
    a.set_ylabel(r"$(f_2/f_1)\,/\,(a_2/a_1)$")
    a.legend(fontsize=7)
    f = cal.fit
    fig.suptitle("SS calibration: " + ", ".join(f"{nm} = {x:.4g} ± {s:.2g}" for nm, x, s in zip(f.names, f.values, f.se))
                 + f"; chi2/dof = {f.chi2_reduced:.3g}" + ("; model.toml: the paper's forms" if cal.paper_kept else ""),
                 fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.07, top=0.93, wspace=0.28, hspace=0.28)  # tight_layout: 3x slower
    return save_figure(fig, path, dpi=100)
