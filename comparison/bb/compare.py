"""DEM profiles beside the theory's solution for the same scene: numbers, verdicts, figures.

**Where the theory's boundaries are in the DEM.**  A bumpy wall is a layer of glued spheres
whose centres lie on a plane ``y_wall``.  The theory's boundary (y = 0 and y = delta) is put at
the plane tangent to the tops of the wall spheres, ``y_wall_bottom + d/2`` and
``y_wall_top - d/2`` (``wall_offset = 0.5`` d, changeable), so the DEM gap compared with the
theory's ``delta`` is ``delta_DEM = (y_wall_top - y_wall_bottom) - 2 wall_offset``: the distance
between the centre planes (what ``summary.json`` reports as ``gap``) less one diameter.  DEM
heights are mapped to the theory's by ``y_theory = y - (y_wall_bottom + wall_offset)``.  Part
of the flowing spheres' volume lies below that plane, in the hollows between wall spheres; the
comparison reports that fraction of the hold-up (``holdup_outside``), which measures how far
the mapping is from exact.

**Distances.**  Relative error of ``s/p`` (DEM: wall tractions, ``-Fx_top/Fy_top``) and of
``delta``; RMS differences of ``nu``, ``u/U`` and ``T^(1/2)`` over the *core*: bins whose
centres lie at least ``core_margin`` (default 1 d) inside both theory boundaries.  Each is set
against a stated tolerance (:data:`TOLERANCES`) for a verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from comparison.bb import walls as walls_mod
from comparison.measure.extract import extract_run
from dem.runfolder import RunFolder
from theory import solve_scene
from theory.kit.errors import ParameterError, RunFolderError
from theory.kit.numfmt import num, to_error
from theory.kit.provenance import dataset_units

#: Tolerances of the verdicts: (value, meaning).
TOLERANCES = {
    "stress_ratio": (0.10, "relative error of s/p"),
    "thickness": (0.10, "relative error of delta"),
    "nu": (0.03, "RMS difference of nu in the core"),
    "u_over_U": (0.05, "RMS difference of u/U in the core"),
    "sqrtT": (0.20, "RMS relative difference of T^(1/2) in the core"),
}

#: The profiles of the figure (``Comparison.profiles``): units and meaning, for results.h5 (datasets.toml's
#: [figure]).  Every position is from the theory's lower boundary (the DEM's mapped by
#: ``y - (y_wall_bottom + wall_offset)``).
FIGURE_PROFILES = dataset_units("figure")

WALL_OFFSET = 0.5   # theory boundary above the wall-sphere centre plane, in d
MAX_WALL_OFFSET = 1.0   # its largest value: the centre of a sphere resting on the wall spheres' tops
CORE_MARGIN = 1.0   # core: at least this far inside both boundaries, in d


@dataclass
class Comparison:
    """Numbers of one DEM run against the theory; ``rows`` hold the verdicts.

    A block of numbers beyond the rows (``walls``, ``energy``) is a field with a dict default:
    :meth:`to_dict` and :meth:`from_dict` carry it through ``comparison.json``, and a section of
    :mod:`comparison.bb.report_validation` draws it in report.md.
    """

    scene: object
    U: float
    dem: dict
    theory: dict
    rows: list
    profiles: dict = field(repr=False)
    mapping: dict = field(default_factory=dict)
    name: str = ""
    #: the boundary measured at each wall and the energy balance (comparison.bb.walls), when the
    #: run has what they need; else {"unavailable": why}
    walls: dict = field(default_factory=dict)
    energy: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(r["verdict"] == "pass" for r in self.rows)

    def to_dict(self) -> dict:
        return {"name": self.name, "scene": self.scene.to_dict() if hasattr(self.scene, "to_dict") else str(self.scene),
                "U": self.U, "dem": self.dem, "theory": self.theory, "rows": self.rows,
                "mapping": self.mapping, "ok": self.ok, "walls": self.walls, "energy": self.energy}

    @classmethod
    def from_dict(cls, data: dict, scene) -> "Comparison":
        """The comparison that :meth:`to_dict` wrote (``comparison.json``) for ``scene``; the
        figure's profiles come from ``figure_profiles`` when the file has them."""
        fp = {k: np.asarray([np.nan if x is None else x for x in v], dtype=float)
              for k, v in (data.get("figure_profiles") or {}).items()}
        return cls(scene, data.get("U", scene.U), data["dem"], data["theory"], data["rows"], fp,
                   data.get("mapping", {}), data.get("name", ""), data.get("walls") or {}, data.get("energy") or {})

    def markdown(self) -> str:
        return markdown_table([self])

    def plot(self, ax=None):
        """nu, u/U and T^(1/2) across the gap: DEM with error bars, theory as lines."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4.5))
        p = self.profiles
        colors = {"nu": "C0", "u_over_U": "C1", "sqrtT": "C2"}
        labels = {"nu": r"$\nu$", "u_over_U": r"$u/U$", "sqrtT": r"$T^{1/2}/(p/\rho)^{1/2}$"}
        for k in ("nu", "u_over_U", "sqrtT"):
            ax.errorbar(p["y"], p[k], yerr=p[k + "_se"], fmt="o", ms=3, capsize=2, color=colors[k],
                        label=f"DEM {labels[k]}")
            ax.plot(p["theory_y"], p["theory_" + k], "-", color=colors[k], label=f"theory {labels[k]}")
        d = self.theory["thickness"]
        for yb in (0.0, d):
            ax.axvline(yb, color="0.6", lw=0.8, ls=":")
        ax.set_xlabel(r"$y/d$ (from the theory's lower boundary)")
        ax.set_title(f"{self.scene.case}, U = {self.U:g}: s/p DEM {self.dem['stress_ratio']:.3f}, "
                     f"theory {self.theory['stress_ratio']:.3f}", fontsize=9)
        ax.legend(fontsize=7, ncol=2)
        return ax


def _rel(a, b):
    return (a - b) / b if b else math.nan


def _verdict(value, tol):
    if value is None or not math.isfinite(value):
        return "n/a"
    return "pass" if abs(value) <= tol else "fail"


def compare(profiles, solution, *, y_wall_bottom: float, y_wall_top: float, U: float | None = None,
            stress_ratio=None, wall_offset: float = WALL_OFFSET, core_margin: float = CORE_MARGIN,
            scene=None, tolerances: dict | None = None, gap_se: float | None = None, name: str = "",
            lower_bounds=(), theory_se: dict | None = None) -> Comparison:
    """Compare DEM ``profiles`` with a theory ``solution`` (duck-typed: ``y, nu, u, T,
    stress_ratio, thickness, converged, profile(y)``).

    ``stress_ratio`` is the DEM's ``(mean, se)`` from the wall forces; without it the profiles'
    core ``-sigma_xy/sigma_yy`` is used.  ``lower_bounds`` names the quantities ("s/p",
    "delta/d") whose standard errors the run could not confirm (summary.json's
    ``se_reliable`` false): their rows say so, and the table prints the error as a bound.
    ``theory_se`` (``{"stress_ratio": se, "thickness": se}``, a calibrated theory's errors from
    :func:`theory.uncertainty.solution_se`) gives those rows a ``theory_se`` and ``z``, the
    difference over the DEM's and the theory's errors combined.
    """
    tol = {k: v[0] for k, v in TOLERANCES.items()}
    tol.update(tolerances or {})
    if not getattr(solution, "converged", False):
        raise ParameterError("solution", getattr(solution, "status", None),
                             "the theory did not converge: nothing to compare with")
    if not (math.isfinite(y_wall_bottom) and math.isfinite(y_wall_top) and y_wall_top > y_wall_bottom):
        raise ParameterError("y_wall_top", y_wall_top, f"must exceed y_wall_bottom = {y_wall_bottom}")
    U = float(solution.U if U is None else U)
    y0 = y_wall_bottom + wall_offset
    delta_dem = (y_wall_top - y_wall_bottom) - 2 * wall_offset
    delta_th = float(solution.thickness)
    yt = profiles.y - y0
    core = (yt >= core_margin) & (yt <= delta_dem - core_margin) & (profiles.nu > 0)
    # DEM stress ratio
    if stress_ratio is not None and stress_ratio[0] is not None:
        sr, sr_se = float(stress_ratio[0]), float(stress_ratio[1] or math.nan)
        sr_source = "wall forces"
    else:
        profiles.check_stress()
        m = core
        s, p = -profiles.sigma_xy[m], profiles.sigma_yy[m]
        sr = float(np.mean(s) / np.mean(p))
        sr_se = float(sr * math.hypot(np.mean(profiles.se("sigma_xy")[m]) / np.mean(s),
                                      np.mean(profiles.se("sigma_yy")[m]) / np.mean(p)))
        sr_source = "core stress profile"
    # theory on the DEM bins of the core (theory frame 0..delta_th)
    inside = core & (yt >= 0) & (yt <= delta_th)
    th = solution.profile(yt[inside]) if inside.any() else {"nu": np.empty(0), "u": np.empty(0), "T": np.empty(0)}
    d_nu = profiles.nu[inside] - th["nu"]
    d_u = profiles.u[inside] / U - th["u"] / U if U > 0 else np.full(inside.sum(), np.nan)
    sqrtT_dem = np.sqrt(profiles.T[inside])
    d_T = sqrtT_dem / np.sqrt(th["T"]) - 1.0

    def rms(x):
        x = x[np.isfinite(x)]
        return float(np.sqrt(np.mean(x * x))) if x.size else math.nan

    vol = profiles.nu * profiles.area * profiles.bin_width
    total = float(np.nansum(vol))
    frac_out = float(np.nansum(vol[(yt < 0) | (yt > delta_dem)]) / total) if total > 0 else math.nan
    rows = [
        {"quantity": "s/p", "dem": sr, "dem_se": sr_se, "theory": float(solution.stress_ratio),
         "distance": _rel(sr, solution.stress_ratio), "measure": "relative error", "tolerance": tol["stress_ratio"]},
        {"quantity": "delta/d", "dem": delta_dem, "dem_se": gap_se, "theory": delta_th,
         "distance": _rel(delta_dem, delta_th), "measure": "relative error", "tolerance": tol["thickness"]},
        {"quantity": "nu (core)", "dem": float(np.mean(profiles.nu[inside])) if inside.any() else math.nan,
         "dem_se": None, "theory": float(np.mean(th["nu"])) if inside.any() else math.nan,
         "distance": rms(d_nu), "measure": "RMS difference", "tolerance": tol["nu"]},
        {"quantity": "u/U (core)", "dem": None, "dem_se": None, "theory": None,
         "distance": rms(d_u), "measure": "RMS difference", "tolerance": tol["u_over_U"]},
        {"quantity": "T^1/2 (core)", "dem": float(np.mean(sqrtT_dem)) if inside.any() else math.nan,
         "dem_se": None, "theory": float(np.mean(np.sqrt(th["T"]))) if inside.any() else math.nan,
         "distance": rms(d_T), "measure": "RMS relative difference", "tolerance": tol["sqrtT"]},
    ]
    for r in rows:
        r["verdict"] = _verdict(r["distance"], r["tolerance"])
        r["dem_se_lower_bound"] = r["quantity"] in lower_bounds and r["dem_se"] is not None
        th_se = (theory_se or {}).get({"s/p": "stress_ratio", "delta/d": "thickness"}.get(r["quantity"], ""))
        if th_se is not None:
            r["theory_se"] = float(th_se)
            both = math.hypot(r["dem_se"] or 0.0, th_se)
            r["z"] = (r["dem"] - r["theory"]) / both if both > 0 else math.nan
    # profiles for the figure
    keep = (profiles.nu > 1e-3) & np.isfinite(profiles.T)
    yy = np.linspace(0.0, delta_th, 101)
    thp = solution.profile(yy)
    with np.errstate(invalid="ignore", divide="ignore"):
        figp = {"y": yt[keep], "nu": profiles.nu[keep], "nu_se": profiles.se("nu")[keep],
                "u_over_U": profiles.u[keep] / U, "u_over_U_se": profiles.se("u")[keep] / U,
                "sqrtT": np.sqrt(profiles.T[keep]),
                "sqrtT_se": 0.5 * profiles.se("T")[keep] / np.sqrt(profiles.T[keep]),
                "theory_y": yy, "theory_nu": thp["nu"], "theory_u_over_U": thp["u"] / U,
                "theory_sqrtT": np.sqrt(thp["T"])}
    dem = {"stress_ratio": sr, "stress_ratio_se": sr_se, "stress_ratio_source": sr_source,
           "thickness": delta_dem, "thickness_se": gap_se, "core_bins": int(inside.sum()), "holdup_outside": frac_out}
    theory = {"stress_ratio": float(solution.stress_ratio), "thickness": delta_th,
              "status": solution.status, "slip_bottom": float(getattr(solution, "slip_bottom", math.nan)),
              "slip_top": float(getattr(solution, "slip_top", math.nan))}
    mapping = {"wall_offset": wall_offset, "y_wall_bottom": y_wall_bottom, "y_wall_top": y_wall_top,
               "theory_y0_in_dem": y0, "core_margin": core_margin,
               "definition": "theory boundary at the plane tangent to the wall spheres (centre plane "
                             "+- wall_offset); delta_DEM = centre-plane gap - 2 wall_offset"}
    return Comparison(scene, U, dem, theory, rows, figp, mapping, name)


#: Where the theory's boundaries sit in the DEM, as the reports say it.
BOUNDARY_NOTE = ("The theory's boundaries sit at the planes tangent to the wall spheres (centre planes +- d/2); "
                 "delta_DEM is the centre-plane gap less one diameter.")


def tolerance_lines(tolerances=TOLERANCES) -> list[str]:
    """The tolerances of the verdicts and where the boundaries sit, as Markdown lines."""
    return ["Tolerances:", ""] + [f"- {what}: {v:g}" for v, what in tolerances.values()] + ["", BOUNDARY_NOTE]


def markdown_table(comparisons) -> str:
    """One Markdown table of every quantity of every run, with its verdict."""
    errors = any("theory_se" in r for c in comparisons for r in c.rows)   # a calibrated theory's errors
    extra = (" theory s.e. | z (both errors) |", "---|---|") if errors else ("", "")
    lines = ["| run | U | quantity | DEM | DEM s.e. | theory | distance | measure | tolerance | verdict |" + extra[0],
             "|---|---|---|---|---|---|---|---|---|---|" + extra[1]]
    for c in comparisons:
        name = c.name or getattr(c.scene, "name", "") or getattr(c.scene, "case", "")
        for r in c.rows:
            dem, se = to_error(r["dem"], r["dem_se"])
            se = ("≥ " if r.get("dem_se_lower_bound") else "") + se
            line = (f"| {name} | {c.U:g} | {r['quantity']} | {dem} | {se} | "
                    f"{num(r['theory'])} | {num(r['distance'], '+.3f')} | {r['measure']} | "
                    f"{r['tolerance']:g} | {r['verdict']} |")
            if errors:
                line += f" {num(r.get('theory_se'), '.2g')} | {num(r.get('z'), '+.1f')} |"
            lines.append(line)
    note = ("\nz: (DEM - theory) over the DEM's and the theory's standard errors combined (the theory's "
            "propagated from the model file's covariance); |z| > 2 says they differ by more than both errors.\n"
            if errors else "")
    return "\n".join(lines) + "\n" + note


def plot_runs(comparisons, curves=None, axes=None):
    """s/p and delta against U: DEM runs (error bars) beside theory curves.

    ``curves`` maps a label to a curve of :func:`theory.curves.against_u` (lists ``U``,
    ``stress_ratio``, ``thickness``); without it only the theory points of the runs are drawn.
    """
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    a1, a2 = axes
    U = np.array([c.U for c in comparisons])
    a1.errorbar(U, [c.dem["stress_ratio"] for c in comparisons],
                yerr=[c.dem["stress_ratio_se"] for c in comparisons], fmt="o", capsize=3, label="DEM")
    a2.errorbar(U, [c.dem["thickness"] for c in comparisons],
                yerr=[c.dem.get("thickness_se") or 0.0 for c in comparisons], fmt="o", capsize=3, label="DEM")
    for label, c in (curves or {}).items():
        a1.plot(c["U"], c["stress_ratio"], "-", label=f"theory {label}")
        a2.plot(c["U"], c["thickness"], "-", label=f"theory {label}")
    if not curves:
        a1.plot(U, [c.theory["stress_ratio"] for c in comparisons], "x", label="theory")
        a2.plot(U, [c.theory["thickness"] for c in comparisons], "x", label="theory")
    a1.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a1.set_ylabel("s/p")
    a2.set_xlabel(r"$U/(p/\rho)^{1/2}$")
    a2.set_ylabel(r"$\delta/d$")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    return axes


def compare_run(run, profiles=None, *, solution=None, wall_offset=WALL_OFFSET, core_margin=CORE_MARGIN,
                spec=None, walls: bool = True, theory_se: dict | None = None, **extract_kwargs) -> Comparison:
    """Extract (unless ``profiles`` given), solve the run's scene, and compare; with ``walls``
    also measure the boundary and the energy balance (:mod:`comparison.bb.walls`)."""

    rf = run if isinstance(run, RunFolder) else RunFolder.open(run)
    if rf.scene.case != "BB":
        raise ParameterError("case", rf.scene.case, "compare needs a BB run (two bumpy walls): an SS run is compared "
                             "with the theory by `shearband calibrate`")
    if profiles is None:
        profiles = extract_run(rf, **extract_kwargs)
    if solution is None:
        solution = solve_scene(rf.scene, spec)
    yb, yt = rf.y_walls
    if yb is None or yt is None:
        raise RunFolderError(rf.path, "summary.json lacks y_wall_bottom / y_wall_top (the wall centre heights)")
    sr = rf.stress_ratio()
    gap = rf.summary.get("gap")
    gap_se = gap.get("se") if isinstance(gap, dict) else None
    sp = rf.summary.get("stress_ratio")
    lower = [q for q, est in (("s/p", sp), ("delta/d", gap))
             if isinstance(est, dict) and est.get("se_reliable") is False]
    c = compare(profiles, solution, y_wall_bottom=yb, y_wall_top=yt, U=rf.scene.U,
                stress_ratio=sr if sr[0] is not None else None, wall_offset=wall_offset,
                core_margin=core_margin, scene=rf.scene, gap_se=gap_se, name=rf.path.name,
                lower_bounds=lower, theory_se=theory_se)
    if walls:
        try:
            c.walls, c.energy = walls_mod.measure(rf, profiles, c, solution)
        except ParameterError as exc:   # a run without contacts or spins: say so, compare the rest
            c.walls = c.energy = {"unavailable": str(exc)}
    return c
