"""The tables and figures of :func:`comparison.bb.bands.analyse`: ``bands.md``, ``bands.png`` (band
thickness, s/p, centre nu and centre shear rate against U, beside the theory) and
``bands-profiles.png`` (u/U and nu across the gap)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from comparison.bb.bands import BED_RATE_FRACTION, DEFINITIONS, SHEARED, in_regime
from theory.kit.files import atomic_path
from theory.kit.numfmt import format_pm, num
from theory.model import BED_FRACTION, PAPER_BE_SLOPES


def _table(head: str, rows) -> list[str]:
    """A Markdown table: the header row ``head`` (``"| a | b |"``), the separator of as many
    columns, and the ``rows``."""
    return [head, "|" + "---|" * (head.count("|") - 1), *rows]


def _dem_row(m) -> str:
    w, se, rg = m["whole"], m["se"], m["regime"]
    return (f"| {m['U']:g} | {format_pm(m['stress_ratio'], m['stress_ratio_se'], '.4f')} | "
            f"{format_pm(m['delta'], m['delta_se'], '.2f')} | "
            + " | ".join(f"{format_pm(w['sheared'][k], se[f'sheared.{k}'], '.2f')} "
                         f"({num(w['sheared'][f'{k}_groups_mean'], '.2f')})" for k in SHEARED)
            + f" | {format_pm(w['sheared']['centroid'], se['sheared.centroid'], '.1f')} | "
            + " | ".join(format_pm(w["band"][d], se[f"band.{d}"], ".2f") for d in DEFINITIONS) + " | "
            f"{format_pm(w['nu_centre'], se['nu_centre'], '.4f')} | "
            f"{format_pm(w['rate_centre'], se['rate_centre'], '.4f')} | "
            f"{format_pm(w['rate_ratio'], se['rate_ratio'], '.2f')} | "
            f"{'yes' if w['bed_by_rate'] else 'no'}, {'yes' if w['bed_by_nu'] else 'no'} | "
            f"{num(m['window'].get('max_overlap'), '.4f')} ({num(rg.get('max_overlap'), '.4f')}) | "
            f"{num(rg.get('solid_fraction'), '.4f')} | "
            f"{m['window'].get('lift_rows')} ({rg.get('top_wall_lift_rows')}) | {rg.get('steady_detected')} | "
            f"{in_regime(m)} ({rg.get('in_theory_regime')}) | "
            f"{num(m['window'].get('t_begin'), '.0f')}-{num(m['window'].get('t_end'), '.0f')} | "
            f"{num(m['wall_time_s'], '.0f')} |")


def _sides_row(m) -> str:
    w, dr, gs, se = m["whole"], m["drift"], m["gap_drift"], m["se"]
    pl = w.get("plug") or {}
    return (f"| {m['U']:g} | " + " | ".join(f"{num(w['bottom'][d], '.2f')} / {num(w['top'][d], '.2f')}"
                                            for d in DEFINITIONS)
            + f" | {num(pl.get('lo'), '.1f')} - {num(pl.get('hi'), '.1f')} | "
            f"{format_pm(pl.get('width'), se.get('plug.width'), '.2f')} | "
            f"{format_pm(pl.get('nu'), se.get('plug.nu'), '.4f')} | "
            f"{format_pm(pl.get('rate_ratio'), se.get('plug.rate_ratio'), '.3f')} | "
            f"{w.get('plug_groups')}/{m['groups']} | "
            f"{format_pm(w['jump_bottom'], se['jump_bottom'], '.3f')} | {num(dr['bottom.rate'], '+.2f')} | "
            f"{num(dr['nu_centre'], '+.4f')} | "
            f"{num(gs.get('first_half'), '.2f')} / {num(gs.get('second_half'), '.2f')} |")


def _before_row(m) -> str:
    b = m.get("before_window") or {}
    return (f"| {m['U']:g} | {num(b.get('t_steady'), '.1f')} | {num(m.get('start'), '.1f')} | "
            f"{num(b.get('gap_min'), '.2f')} - {num(b.get('gap_max'), '.2f')} | "
            f"{num(b.get('max_overlap'), '.4f')} ({num(b.get('max_overlap_time'), '.1f')}) |")


def _theory_row(m) -> str:
    t = m["theory"]
    dfs = t.get("definitions", {})
    return (f"| {m['U']:g} | {'bed + 2 BE bands' if t['split'] else 'BB'} | "
            f"{num(t['be_stress_ratio'] if t['split'] else math.nan, '.4f')} | {num(t['bb_stress_ratio'], '.4f')} | "
            f"{num(t['bb_delta'], '.2f')} | {num(t['be_band'], '.3f')} | {num(t['bed'], '.2f')} | "
            + " | ".join(num(dfs.get(d), ".2f") for d in ("half_participation", "half_above_fraction")
                         + DEFINITIONS)
            + f" | {num(t.get('nu_centre'), '.4f')} | {num(t.get('rate_ratio'), '.3f')} |")


def markdown(res) -> str:
    th, runs = res["theory"], res["runs"]
    L = [f"# Band thickness of BB runs at H = {th['H']:g}", "",
         f"Theory (`theory.transition`): U_split = {th['U_split']:.4g} (BB centre reaches nu_bed = "
         f"{th['nu_bed']:.5g}), U_fill = {th['U_fill']:.4g} (bed vanishes), U_ri = {th['U_ri']:.4g} (bands 1 d; "
         f"plateau s/p = {th['plateau']:.4g}).", "",
         "## DEM (band: mean of the bottom and top band, or the one band where a wall moves with the plug; ± one standard error over time groups)", ""]
    L += _table("| U | s/p | delta/d | sheared width, participation (groups mean) | sheared width above half max "
                "(groups mean) | shear centroid y/d | band integral | band u90 | band rate | band nu | nu centre | "
                "du/dy centre | centre / mean rate | bed? (rate, nu) | max overlap, window (production) | solid frac | "
                "lift rows, window (production) | steady (dem) | in regime, window (production) | t window | wall s |",
                map(_dem_row, runs))
    L += ["", "Each band by side (bottom / top); the plug (unsheared region of the rate definition: where it "
          "lies, its width, nu and shear rate over the mean rate; in how many time groups one was found); the "
          "share of the velocity difference taken by the bottom band; and drifts (mean of the last half of the "
          "time groups less the first half) and the gap in the first and second half:", ""]
    L += _table("| U | integral bottom / top | u90 bottom / top | rate bottom / top | nu bottom / top | plug from - to | "
                "plug width | plug nu | plug / mean rate | plug in groups | bottom jump share | drift rate band (bottom) | "
                "drift nu centre | gap first / second half |", map(_sides_row, runs))
    L += ["", "Production before the measured window (left out): dem's steady-state time, the range of "
          "delta/d and the largest overlap (and when):", ""]
    L += _table("| U | t_steady (dem) | window from | delta/d range before | max overlap before (at t) |",
                map(_before_row, runs))
    L += ["", "## Theory at the same U", ""]
    L += _table("| U | branch | s/p (split) | s/p BB | delta/d BB | BE band at U/2 | bed | half sheared width, "
                "participation | half sheared width above half max | band integral | "
                "band u90 | band rate | band nu | nu centre | centre / mean rate |", map(_theory_row, runs))
    s = res["slopes"]
    L += ["", "## Slopes d(band/d)/d(U_band), U_band = U/2 (least squares over the runs)", ""]
    L += _table("| | half sheared width, participation | half sheared width above half max | integral | u90 | rate | "
                "nu |",
                ["| DEM | " + " | ".join(format_pm(*s[d], ".2f") for d in ("half_participation", "half_above_fraction")
                                         + DEFINITIONS) + " |",
                 "| theory, same definition | " + " | ".join(num(s[f"theory_{d}"][0], ".2f") for d in
                                                             ("half_participation", "half_above_fraction")
                                                             + DEFINITIONS) + " |"])
    L += ["", f"Theory BE band at U/2 (its own delta): slope {num(s['theory_be'][0], '.2f')}; the paper states "
          f"{PAPER_BE_SLOPES[0]:g} to {PAPER_BE_SLOPES[1]:g} for BE bands (Sec. III, Fig. 3b).", ""]
    st = res["settings"]
    L += [f"Definitions (comparison/bands): rate = distance from the wall to where du/dy (over "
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

    _panel(ax["sp"], U, [m["stress_ratio"] for m in runs], [m["stress_ratio_se"] or 0 for m in runs], "DEM",
           [(Ug, [r["be_stress_ratio"] if r["split"] else np.nan for r in rows], "k-", "theory, bed + 2 BE bands"),
            (Ug, [r["bb_stress_ratio"] for r in rows], "k--", "theory BB (no bed)")],
           (th["plateau"], "0.6", "theory rate-independent plateau"), "s/p: the DEM against the theory's two branches")
    _panel(ax["nu"], U, [m["whole"]["nu_centre"] for m in runs], [m["se"]["nu_centre"] for m in runs], "DEM centre",
           [(Ug, [r["bb_centre_nu"] for r in rows], "k--", "theory BB centre")],
           (th["nu_bed"], "C3", f"nu_bed = {BED_FRACTION:g} nu_s"), r"$\nu$ at the centre, against the bed's")
    _panel(ax["rate"], U, [m["whole"]["rate_ratio"] for m in runs], [m["se"]["rate_ratio"] for m in runs], "DEM",
           [(Ug, [r.get("rate_ratio", np.nan) for r in rows], "k-", "theory (its branch)")],
           (BED_RATE_FRACTION, "C3", "bed criterion of gather"), "centre shear rate / mean rate (a bed: about 0)")
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.14, top=0.96, hspace=0.62, wspace=0.25)
    with atomic_path(path_bands) as tmp:     # the layout is set by hand: no tight bounding box
        fig.savefig(tmp, dpi=90)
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
    with atomic_path(path_profiles) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


def _panel(a, U, dem, se, dem_label, curves, line, title) -> None:
    """One of the lower panels of bands.png: the DEM with its errors against U, the theory's
    ``curves`` ((x, y, format, label) each), a dotted reference ``line`` (y, colour, label),
    the title, and the legend below the panel."""
    a.errorbar(U, dem, yerr=se, fmt="o", color="C0", capsize=3, label=dem_label)
    for x, y, fmt, label in curves:
        a.plot(x, y, fmt, label=label)
    a.axhline(line[0], color=line[1], ls=":", label=line[2])
    a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a.set_title(title, fontsize=9)
    a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.17), frameon=False)
