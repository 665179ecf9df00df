"""``shearband decompose``: is the theory-DEM gap of a BB run the bulk's or the walls'?

For each run folder up to five solutions of the theory are set against the DEM:

(a) ``paper``: the paper's bulk closures with its wall conditions (Eqs. 11-12);
(b) ``calibrated``: the calibrated bulk (a model file, ``--model``) with Eqs. 11-12;
(c) ``paper + DEM walls``: the paper's bulk with the slip and the fluctuation-energy flux
    measured at each DEM wall imposed in place of Eqs. 11-12 (the hybrid solve);
(d) ``calibrated + DEM walls``;
(e) ``calibrated + wall law``: the calibrated bulk with the model file's wall law
    (:mod:`theory.walllaw`, fitted by ``calibrate --walls`` on other runs) at the walls, a
    prediction that uses nothing measured in this run.

Without a model file (b), (d) and (e) are reported as not available, and (e) also where the
model file has no wall law for the run's wall build.  Each row gives s/p, delta/d
and the RMS differences of the core profiles (nu, u/U, T^1/2) against the DEM, as
:func:`comparison.bb.compare.compare` measures them.  The split of the s/p gap of the paper's
theory, ``gap(a) = s/p(DEM) - s/p(a)``: the walls' part is what imposing the DEM's walls
removes, ``(gap(a) - gap(c)) / gap(a)``; the bulk's part is what remains, ``gap(c)/gap(a)``
(and likewise for the profiles' RMS differences).  With a calibrated bulk, (b) and (d) split
its gap the same way.

The measured walls are the ``walls`` block of the comparison (:mod:`comparison.bb.walls`): the
contact-weighted slip (``--slip profile``: the mean velocity at the theory's boundary plane)
and Q_B = s u_slip - D_wall.
"""

from __future__ import annotations

import math

import numpy as np

from comparison.bb.compare import compare, compare_run
from comparison.measure.extract import extract_run
from dem.runfolder import RunFolder
from theory import solve_scene
from theory.kit.errors import ParameterError
from theory.kit.files import save_figure
from theory.kit.numfmt import format_pm
from theory.modelfile import spec_of

#: each variant: its letter, its legend, its colour and line style in the figures
VARIANT = {"paper": ("(a)", "paper bulk, Eqs. 11-12", "C0", "-"),
           "calibrated": ("(b)", "calibrated bulk, Eqs. 11-12", "C1", "-"),
           "paper + DEM walls": ("(c)", "paper bulk, DEM walls", "C0", "--"),
           "calibrated + DEM walls": ("(d)", "calibrated bulk, DEM walls", "C1", "--"),
           "calibrated + wall law": ("(e)", "calibrated bulk, fitted wall law", "C2", ":")}
VARIANTS = tuple(VARIANT)
QUANTITIES = ("s/p", "delta/d", "nu (core)", "u/U (core)", "T^1/2 (core)")
SLIPS = ("contact", "profile")


def measured_walls(comparison, slip: str = "contact") -> tuple[tuple, tuple]:
    """(slip (bottom, top), flux into the flow (bottom, top)) measured at the DEM walls."""
    w = comparison.walls
    if not w or "unavailable" in w:
        raise ParameterError("walls", None, f"run {comparison.name}: the walls were not measured "
                             f"({(w or {}).get('unavailable', 'no walls block')})")
    key = "slip" if slip == "contact" else "slip_profile"
    slips = tuple(max(0.0, float(w[s][key]["mean"])) for s in ("bottom", "top"))
    flux = tuple(float(w[s]["energy_flux"]["mean"]) for s in ("bottom", "top"))
    return slips, flux


def _solve(scene, model=None, wall_slip=None, wall_flux=None, wall_law=None):
    """One variant's solution: the paper's or the calibrated bulk (``model``), with the paper's
    walls, the measured ones (``wall_slip``, ``wall_flux``) or the wall law."""
    kw = {}
    if wall_slip is not None:
        kw.update(wall_slip=wall_slip, wall_flux=wall_flux)
    if wall_law is not None:
        kw["wall_law"] = wall_law
    return solve_scene(scene, spec_of(model) if model is not None else None, **kw)


def decompose_run(run, model=None, slip: str = "contact", profiles=None, model_name: str = "",
                  wall_law=None) -> dict:
    """The solutions of one run folder against its DEM (module docstring); ``wall_law``: the
    model file's law for this run's wall build, or None."""

    if slip not in SLIPS:
        raise ParameterError("--slip", slip, f"must be one of {', '.join(SLIPS)}")

    rf = run if isinstance(run, RunFolder) else RunFolder.open(run)
    prof = profiles if profiles is not None else extract_run(rf, reader="numpy")
    base = compare_run(rf, prof)
    slips, flux = measured_walls(base, slip)
    scene = rf.scene
    yb, yt = rf.y_walls
    sr = rf.stress_ratio()
    out = {"run": scene.name or rf.path.name, "folder": str(rf.path), "scene": scene.name, "scene_hash": scene.hash, "U": scene.U, "H": scene.H,
           "psi": scene.psi, "mu": scene.mu, "model": model_name or None, "slip_definition": slip,
           "dem": {"s/p": base.dem["stress_ratio"], "s/p_se": base.dem["stress_ratio_se"],
                   "delta/d": base.dem["thickness"]},
           "walls_imposed": {"slip": list(slips), "energy_flux": list(flux)},
           "energy_closure": base.energy.get("closure"), "energy_closure_se": base.energy.get("closure_se"),
           "variants": {}, "profiles": {}}
    out["profiles"]["DEM"] = {k: np.asarray(v).tolist() for k, v in base.profiles.items()
                              if not k.startswith("theory_")}
    for name in VARIANTS:
        calibrated = name.startswith("calibrated")
        hybrid = name.endswith("DEM walls")
        law = name.endswith("wall law")
        if calibrated and model is None:
            out["variants"][name] = {"available": False, "why": "no model file (--model): the calibrated bulk "
                                     "is not invented"}
            continue
        if law and wall_law is None:
            out["variants"][name] = {"available": False, "why": "the model file has no wall law for this wall build"}
            continue
        sol = _solve(scene, model if calibrated else None, slips if hybrid else None, flux if hybrid else None,
                     wall_law if law else None)
        if not sol.converged:
            out["variants"][name] = {"available": False, "why": f"the theory did not converge ({sol.status})"}
            continue
        c = compare(prof, sol, y_wall_bottom=yb, y_wall_top=yt, U=scene.U,
                    stress_ratio=sr if sr[0] is not None else None, scene=scene, name=rf.path.name)
        rows = {r["quantity"]: r for r in c.rows}
        out["variants"][name] = {
            "available": True,
            "s/p": float(sol.stress_ratio), "delta/d": float(sol.thickness),
            "slip": [float(sol.slip_bottom), float(sol.slip_top)],
            "distance": {q: rows[q]["distance"] for q in QUANTITIES},
        }
        out["profiles"][name] = {"y": c.profiles["theory_y"].tolist(), "nu": c.profiles["theory_nu"].tolist(),
                                 "u_over_U": c.profiles["theory_u_over_U"].tolist(),
                                 "sqrtT": c.profiles["theory_sqrtT"].tolist()}
    out["split"] = gap_shares(out)
    return out


def gap_shares(d: dict) -> dict:
    """Walls' and bulk's shares of each gap, for the paper's bulk and the calibrated one."""
    v = d["variants"]
    res = {}
    for bulk, with_walls in (("paper", "paper + DEM walls"), ("calibrated", "calibrated + DEM walls")):
        a, c = v.get(bulk, {}), v.get(with_walls, {})
        if not (a.get("available") and c.get("available")):
            continue
        r = {}
        for q in QUANTITIES:
            if q in ("s/p", "delta/d"):   # DEM - theory, the sign of compare's errors
                ga, gc = d["dem"][q] - a[q], d["dem"][q] - c[q]
            else:
                ga, gc = a["distance"][q], c["distance"][q]
            ok = ga is not None and gc is not None and math.isfinite(ga) and math.isfinite(gc) and ga != 0
            r[q] = {"gap": ga, "gap_with_dem_walls": gc,
                    "walls_share": (ga - gc) / ga if ok else None, "bulk_share": gc / ga if ok else None}
        res[bulk] = r
    return res


def _f(x, fmt=".4g"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def markdown(results: list) -> str:
    """One table of every run and variant, and the split of the gaps."""
    lines = ["| run | variant | s/p | s/p error | delta/d | delta error | RMS nu | RMS u/U | RMS T^1/2 (rel.) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for d in results:
        dem = d["dem"]
        lines.append(f"| {d['run']} | DEM | {format_pm(dem['s/p'], dem['s/p_se'])} | | {dem['delta/d']:.3f} | | | | |")
        for name in VARIANTS:
            v = d["variants"][name]
            if not v["available"]:
                lines.append(f"| {d['run']} | {name} | not available: {v['why']} | | | | | | |")
                continue
            dist = v["distance"]
            lines.append(f"| {d['run']} | {name} | {v['s/p']:.4f} | {_f(dist['s/p'], '+.3f')} | {v['delta/d']:.3f} | "
                         f"{_f(dist['delta/d'], '+.3f')} | {_f(dist['nu (core)'], '.3f')} | "
                         f"{_f(dist['u/U (core)'], '.3f')} | {_f(dist['T^1/2 (core)'], '.3f')} |")
    lines += ["", "Errors as `shearband compare` reports them: (DEM - theory)/theory for s/p and delta/d; RMS "
              "differences over the core bins (at least 1 d inside both boundaries) for the profiles.", "",
              "Split of each gap of the theory (walls: the part that imposing the DEM's measured slip and "
              "energy flux removes; bulk: the part that remains):", "",
              "| run | bulk | quantity | gap (Eqs. 11-12) | gap (DEM walls) | walls' share | bulk's share |",
              "|---|---|---|---|---|---|---|"]
    for d in results:
        for bulk, r in d["split"].items():
            for q, x in r.items():
                lines.append(f"| {d['run']} | {bulk} | {q} | {_f(x['gap'], '+.4f')} | "
                             f"{_f(x['gap_with_dem_walls'], '+.4f')} | {_f(x['walls_share'], '.0%')} | "
                             f"{_f(x['bulk_share'], '.0%')} |")
    lines += ["", "Imposed walls (bottom, top): " + "; ".join(
        f"{d['run']}: slip {d['walls_imposed']['slip'][0]:.4f}, {d['walls_imposed']['slip'][1]:.4f} "
        f"({d['slip_definition']}), Q_B {d['walls_imposed']['energy_flux'][0]:+.4f}, "
        f"{d['walls_imposed']['energy_flux'][1]:+.4f}" for d in results), ""]
    return "\n".join(lines)


def plot(d: dict, path) -> None:
    """One figure per run: u/U, T^1/2 and nu across the gap (one quantity per panel, DEM
    points, the available variants as lines), and s/p of each variant against the DEM."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(14, 3.9), gridspec_kw={"width_ratios": [1, 1, 1, 0.8]})
    dem = d["profiles"]["DEM"]
    panels = (("u_over_U", r"$u/U$", "velocity"), ("sqrtT", r"$T^{1/2}/(p/\rho)^{1/2}$", "fluctuation velocity"),
              ("nu", r"$\nu$", "volume fraction"))
    handles = {}
    for ax, (key, label, title) in zip(axes, panels):
        h = ax.errorbar(dem["y"], dem[key], yerr=dem.get(key + "_se"), fmt="o", ms=2.5, color="k", capsize=0,
                        elinewidth=0.6)
        handles["DEM"] = h
        for name in VARIANTS:
            p = d["profiles"].get(name)
            if p is None:
                continue
            c, ls = VARIANT[name][2:]
            (line,) = ax.plot(p["y"], p[key], ls, color=c, lw=1.4)
            handles[name] = line
        ax.set_xlabel(r"$y/d$ from the theory's lower boundary")
        ax.set_title(f"{title}: {label}", fontsize=9)
        if key == "nu":   # the core, not the dilute bins in the hollows of the walls
            core = [x for x in dem["nu"] if x > 0.3]
            ax.set_ylim(min(core) - 0.03, max(core) + 0.03)
    ax = axes[3]
    names = ["DEM"] + [n for n in VARIANTS if d["variants"][n]["available"]]
    vals = [d["dem"]["s/p"]] + [d["variants"][n]["s/p"] for n in names[1:]]
    colors = ["k"] + [VARIANT[n][2] for n in names[1:]]
    hatches = [""] + ["//" if n.endswith("DEM walls") else "" for n in names[1:]]
    bars = ax.bar(range(len(names)), vals, color=colors, alpha=0.75)
    for b, h in zip(bars, hatches):
        b.set_hatch(h)
    ax.errorbar([0], [d["dem"]["s/p"]], yerr=[d["dem"]["s/p_se"]], fmt="none", ecolor="0.5", capsize=3)
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(["DEM"] + [VARIANT[n][0] for n in names[1:]])
    lo = min(vals) * 0.9
    ax.set_ylim(lo, max(vals) * 1.03)
    ax.set_title("stress ratio s/p", fontsize=9)
    labels = {"DEM": "DEM"} | {n: f"{v[0]} {v[1]}" for n, v in VARIANT.items()}
    fig.legend([handles[k] for k in handles], [labels[k] for k in handles], loc="lower center",
               ncol=len(handles), fontsize=8, frameon=False, bbox_to_anchor=(0.5, -0.02))
    fig.suptitle(f"{d['run']}: is the gap the bulk's or the walls'?", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    save_figure(fig, path)


def plot_gaps(results: list, path) -> None:
    """The s/p error of each variant against 1/H, runs grouped by mu and psi: a wall error falls
    with H, a bulk error does not."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    calibrated = any(d["variants"]["calibrated"].get("available") for d in results)
    fig, axes = plt.subplots(1, 2 if calibrated else 1, figsize=(10 if calibrated else 5.5, 4), sharey=True,
                             squeeze=False)
    axes = axes[0]
    panels = [(axes[0], ("paper", "paper + DEM walls"), "paper bulk")]
    if calibrated:
        panels.append((axes[1], ("calibrated", "calibrated + DEM walls"), "calibrated bulk"))
    groups = sorted({(d["mu"], round(d["psi"], 6)) for d in results})
    for ax, variants, title in panels:
        for k, (mu, psi) in enumerate(groups):
            runs = sorted((d for d in results if (d["mu"], round(d["psi"], 6)) == (mu, psi)), key=lambda d: d["H"])
            for name in variants:
                pts = [(1.0 / d["H"], 100 * d["variants"][name]["distance"]["s/p"],
                        100 * d["dem"]["s/p_se"] / d["variants"][name]["s/p"]) for d in runs
                       if d["variants"][name].get("available")]
                if not pts:
                    continue
                x, y, e = zip(*pts)
                ax.errorbar(x, y, yerr=e, fmt=("o-" if name in ("paper", "calibrated") else "s--"), color=f"C{k}",
                            capsize=3, label=f"mu = {mu:g}, psi = {math.degrees(psi):.0f} deg: "
                              f"{'Eqs. 11-12' if name in ('paper', 'calibrated') else 'DEM walls'}")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xlabel("1/H")
        ax.set_title(f"{title}: s/p error against 1/H (a wall error falls with H)", fontsize=9)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    axes[0].set_ylabel("(DEM - theory)/theory of s/p, %")
    fig.tight_layout()
    save_figure(fig, path)


