"""Figures 2-6 of the paper, the simple-shear rheology, and the claims table, written to a folder.

``shearband paper --out DIR`` calls :func:`write_paper`.  matplotlib is imported only here.
Every file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from theory.kit.files import atomic_path, atomic_write, save_figure
from theory.kit.provenance import dataset_units, write_dataset, write_h5_attrs
from theory.model import Model
from theory.paper import CURVES, FIG5_U, PaperData, claims, claims_markdown, paper_curves
from theory.simple_shear import rheology
from theory.solution import PROFILE_UNITS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path):
    save_figure(fig, path, dpi=130)


STYLES = {"EE": "-", "BE psi=pi/4 mu=0.5": "-", "BE psi=pi/6 mu=0.5": "--", "BE psi=pi/6 mu=0.1": "-.",
          "BB H=10": "-", "BB H=50": "--", "BB H=5": "-."}


def _two_panel(data: PaperData, labels, title, path, yield_lines):
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for lab in labels:
        c = data.curves[lab]
        a.plot(c.U, c.stress_ratio, STYLES[lab], color="k", label=lab)
        b.plot(c.U, c.thickness, STYLES[lab], color="k", label=lab)
    for value, text in yield_lines:
        a.axhline(value, ls=":", color="0.4", lw=1)
        a.annotate(text, (0.98, value), xycoords=("axes fraction", "data"), ha="right", va="bottom", fontsize=8)
    a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a.set_ylabel(r"$s/p$")
    a.set_title("(a)")
    b.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    b.set_ylabel(r"$\delta/d$")
    b.set_title("(b)")
    a.legend(fontsize=8)
    fig.suptitle(title)
    _save(fig, path)


def fig5(data: PaperData, path: Path):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, U, tag in zip(axes, FIG5_U, ("(a)", "(b)")):
        s = data.fig5[U]
        yy = np.linspace(0, s.thickness, 201)
        p = s.profile(yy)
        xi = yy / s.thickness
        ax.plot(p["nu"], xi, "-", color="k", label=r"$\nu$")
        ax.plot(p["u"] / U, xi, "--", color="k", label=r"$u/U$")
        rT = np.sqrt(p["T"])
        ax.plot(rT / rT.max(), xi, "-.", color="k", label=r"$T^{1/2}/T^{1/2}_{max}$")
        ax.set_title(f"{tag} BB, H = 10, U = {U:g}")
        ax.set_xlabel("profiles")
    axes[0].set_ylabel(r"$y/\delta$")
    axes[0].legend(fontsize=8)
    _save(fig, path)


def fig6(data: PaperData, path: Path):
    plt = _plt()
    t = data.fig6
    fig, ax = plt.subplots(figsize=(6, 4))
    U, r, reg = t.composite()
    ax.plot(t.U, t.bb_stress_ratio, "-", color="k", label="BB (centre below the bed fraction)")
    realised = np.where(t.U >= t.U_ri, t.be_stress_ratio, np.nan) if math.isfinite(t.U_ri) else t.be_stress_ratio
    ax.plot(t.U, realised, "--", color="k", label=r"two BE bands and a bed ($\Delta \geq 0$)")
    ax.plot(t.U, np.where(np.isnan(realised), t.be_stress_ratio, np.nan), "--", color="0.7", lw=0.8,
            label="BE bands thinner than d (not realised)")
    if math.isfinite(t.U_ri):
        ax.plot([t.U.min(), t.U_ri], [t.plateau, t.plateau], ":", color="k", lw=2, label="rate-independent")
    for x, name in ((t.U_ri, r"$U_{ri}$"), (t.U_split, r"$U_{split}$"), (t.U_fill, r"$U_{fill}$")):
        if math.isfinite(x):
            ax.axvline(x, color="0.6", lw=0.8)
            ax.annotate(name, (x, 0.02), xycoords=("data", "axes fraction"), ha="left", va="bottom", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    ax.set_ylabel(r"$s/p$")
    ax.set_title(f"BB -> BE transition, H = {t.H:g}")
    ax.legend(fontsize=7)
    _save(fig, path)


def fig_rheology(path: Path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 4))
    for lab, kw in (("mu = 0.5", {}), ("mu = 0.1", {"epsilon": 0.59, "nu_s": 0.613})):
        r = rheology(400, **kw)
        ax.plot(r["inertial_parameter"], r["stress_ratio"], label=lab)
    ax.set_xscale("log")
    ax.set_xlabel("inertial parameter I")
    ax.set_ylabel("s/p (simple shear)")
    ax.legend()
    _save(fig, path)


#: Units and meaning of the datasets of paper.h5 (datasets.toml's [paper]; the profiles of Fig. 5: PROFILE_UNITS).
PAPER_UNITS = dataset_units("paper")


def write_h5(data: PaperData, path: Path):
    import h5py

    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        write_h5_attrs(f, {"content": "curves of Berzi & Jenkins 2015, Figs. 2-6", "doi": "10.1063/1.4914920",
                           "units": "d, rho, p = 1; each dataset's units attribute"})
        for label, c in data.curves.items():
            g = f.create_group(label)
            g.attrs["case"] = c.case
            g.attrs["params"] = json.dumps(c.solutions[0].params)
            write_dataset(g, "U", c.U, *PAPER_UNITS["U"])
            write_dataset(g, "stress_ratio", c.stress_ratio, *PAPER_UNITS["stress_ratio"])
            write_dataset(g, "thickness", c.thickness, *PAPER_UNITS["thickness"])
            write_dataset(g, "status", np.array([s.status for s in c.solutions], dtype="S"), *PAPER_UNITS["status"])
        for U, s in data.fig5.items():
            g = f.create_group(f"fig5/U={U:g}")
            for name in ("y", "nu", "u", "T", "Q"):
                write_dataset(g, name, getattr(s, name), *PROFILE_UNITS[name],
                              **({"origin": "the theory's lower boundary"} if name == "y" else {}))
        t = data.fig6
        g = f.create_group("fig6")
        write_dataset(g, "U", t.U, "(p/rho)^1/2", "the top wall's velocity (of the BB branch; each BE band is "
                      "sheared at U/2)")
        for name in ("bb_stress_ratio", "be_stress_ratio", "be_thickness", "bed_thickness", "bb_centre"):
            write_dataset(g, name, getattr(t, name), *PAPER_UNITS[name])
        for name in ("U_split", "U_fill", "U_ri", "plateau", "nu_bed"):
            g.attrs[name] = getattr(t, name)


def write_paper(out: Path, n_points: int = 60, explore: bool = True, progress=sys.stderr) -> dict:
    """Compute the paper's curves and claims, write figures, tables and HDF5 to ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = (lambda msg: print(msg, file=progress, flush=True)) if progress else (lambda msg: None)
    t0 = time.perf_counter()
    say(f"solving the paper's curves ({len(CURVES)} x {n_points} points, Fig. 5 profiles, Fig. 6 transition) ...")
    data = paper_curves(n_points)
    t1 = time.perf_counter()
    say(f"  done in {t1 - t0:.2f} s; checking the claims of the text{' (with explorations)' if explore else ''} ...")
    rows = claims(data, explore=explore)
    t2 = time.perf_counter()
    say(f"  done in {t2 - t1:.2f} s; writing figures ...")
    y05, y01 = Model().yield_stress_ratio(), Model(epsilon=0.59, nu_s=0.613).yield_stress_ratio()
    _two_panel(data, ["EE"], "Fig. 2: two erodible boundaries", out / "fig2.png", [(y05, "yield, mu = 0.5")])
    _two_panel(data, ["BE psi=pi/4 mu=0.5", "BE psi=pi/6 mu=0.5", "BE psi=pi/6 mu=0.1"],
               "Fig. 3: bumpy and erodible boundaries", out / "fig3.png",
               [(y05, "yield, mu = 0.5"), (y01, "yield, mu = 0.1")])
    _two_panel(data, ["BB H=10", "BB H=50", "BB H=5"], "Fig. 4: two bumpy boundaries", out / "fig4.png",
               [(y05, "yield, mu = 0.5")])
    fig5(data, out / "fig5.png")
    fig6(data, out / "fig6.png")
    fig_rheology(out / "rheology.png")
    atomic_write(out / "claims.md", "# Claims of Berzi & Jenkins (2015) against this implementation\n\n"
                "Made by `shearband paper`. Verdicts: holds, partly (the overall direction matches but the "
                "curve is not monotone, or only part of a compound claim holds), fails.\n\n" + claims_markdown(rows))
    atomic_write(out / "claims.json", json.dumps({"claims": rows, "extra": data.extra}, indent=1, default=float))
    write_h5(data, out / "paper.h5")
    held = sum(r["verdict"] == "holds" for r in rows)
    say(f"wrote {out}/fig2-6.png, rheology.png, claims.md, claims.json, paper.h5 "
        f"({held}/{len(rows)} claims hold; {time.perf_counter() - t0:.1f} s in all)")
    return {"claims": rows, "out": str(out)}
