"""The table and the figure of ``shearband gather``: ``sweep.md`` (each run beside the theory,
its band thickness beside a bed, the slopes) and ``sweep.png`` (s/p and delta/d against U)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from comparison.bb.bands import RATE_FRACTION, SMOOTH
from theory.kit.files import save_figure
from theory.kit.numfmt import num, to_error
from theory.model import PAPER_BE_SLOPES


def markdown(rows, curves, missing=()) -> str:
    lines = ["# Sweep: DEM beside theory", "",
             "| scene | case | H | U | s/p DEM | s.e. | s/p theory | delta/d DEM | delta/d theory | "
             "band/d DEM (bed) | BE delta/d at U/2 | verdicts | in regime |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = r.get("band") or {}
        be = ""
        label = f"{r['case']} H={r['H']:g}" if r.get("H") is not None else r["case"]
        c = curves.get(label, {})
        if c.get("be_U"):
            be = num(float(np.interp(r["U"], c["be_U"], c["be_band"], left=np.nan, right=np.nan)), ".3g")
        band = f"{num(b.get('band'), '.3g')} ({num(b.get('bed'), '.3g')})" if b.get("has_bed") else "no bed"
        verdicts = ", ".join(f"{k}: {v}" for k, v in (r.get("verdicts") or {}).items())
        sp, sp_se = to_error(r["dem_stress_ratio"], r["dem_stress_ratio_se"], ".4f")
        lines.append(f"| {r['name']} | {r['case']} | {num(r.get('H'), 'g') if r.get('H') is not None else '-'} | "
                     f"{r['U']:g} | {sp} | {sp_se} | "
                     f"{num(r['theory_stress_ratio'], '.4f')} | {num(r['dem_thickness'], '.3f')} | "
                     f"{num(r['theory_thickness'], '.3f')} | {band} | {be or '-'} | {verdicts} | "
                     f"{r.get('in_theory_regime')} |")
    bedded = [r for r in rows if (r.get("band") or {}).get("has_bed")]
    if len(bedded) >= 2:
        U = np.array([r["U"] / 2 for r in bedded])
        d = np.array([r["band"]["band"] for r in bedded])
        slope = float(np.polyfit(U, d, 1)[0])
        lines += ["", f"DEM band thickness against the band's velocity U/2, over the {len(bedded)} runs with a "
                  f"bed: slope {slope:.3g} d per (p/rho)^1/2; the paper states {PAPER_BE_SLOPES[0]:g} to "
                  f"{PAPER_BE_SLOPES[1]:g} for BE flows."]
    for label, c in curves.items():
        if c.get("be_slope_at_U"):
            lines += ["", f"Theory BE slope d(delta/d)/dU_band of one BE band ({label} range), at the band's "
                      "velocity U_band = U/2 = " +
                      ", ".join(f"{k}: {v:.3g}" for k, v in c["be_slope_at_U"].items())]
    if missing:
        lines += ["", "Missing or unfinished:", ""] + [f"- {m['folder']}: {m['error']}" for m in missing]
    lines += ["", "Band thickness: the bed is the plug of comparison/bands (the unsheared region between the two "
              f"bands, each ending where du/dy over {SMOOTH:g} d first falls below {RATE_FRACTION:g} of its value at "
              "the wall); each band is (delta - bed)/2, beside the theory's BE thickness at U/2 (each band is "
              "sheared at U/2).", ""]
    return "\n".join(lines)


def plot(rows, curves, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker


    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    labels = list(curves)
    for k, label in enumerate(labels):
        col = f"C{k % 10}"
        c = curves[label]
        a1.plot(c["U"], c["stress_ratio"], "-", color=col, label=f"theory {label}")
        a2.plot(c["U"], c["thickness"], "-", color=col, label=f"theory {label}")
        rs = [r for r in rows if (f"{r['case']} H={r['H']:g}" if r.get("H") is not None else r["case"]) == label]
        U = [r["U"] for r in rs]
        a1.errorbar(U, [r["dem_stress_ratio"] for r in rs], yerr=[r["dem_stress_ratio_se"] or 0 for r in rs],
                    fmt="o", color=col, capsize=3, label=f"DEM {label}")
        a2.plot(U, [r["dem_thickness"] for r in rs], "o", color=col, label=f"DEM {label}")
        bed = [r for r in rs if (r.get("band") or {}).get("has_bed")]
        if bed:
            a2.plot(c.get("be_U", []), c.get("be_band", []), "--", color=col, label=f"theory BE band at U/2 ({label})")
            a2.plot([r["U"] for r in bed], [r["band"]["band"] for r in bed], "s", mfc="none", color=col,
                    label=f"DEM band beside a bed ({label})")
            Ub = np.array(sorted(r["U"] for r in bed))
            for slope, ls in zip(PAPER_BE_SLOPES, (":", "-.")):
                a2.plot(Ub, slope * Ub / 2, ls, color="0.5", lw=0.8, label=f"paper BE slope {slope:g} (through 0)")
    for a, yl in ((a1, "s/p"), (a2, r"$\delta/d$")):
        a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
        a.set_ylabel(yl)
        a.set_xscale("log")
        a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        a.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        a.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        a.legend(fontsize=6)
    save_figure(fig, path)
