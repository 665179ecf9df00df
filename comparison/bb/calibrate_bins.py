"""Calibration of the model functions g0 and f0 from DEM bins.

In each bin of the core the constitutive relations of Table I are inverted (d = rho = 1;
:func:`theory.inversion.closures`, the inversion the SS calibration uses)::

    g0 = p / (2 (1 + e) nu^2 T)                  from  p = rho f1 T,  f1 = 2 (1 + e) nu G,  G = nu g0
    f2 = s / (T^(1/2) u')                         from  s = rho d f2 T^(1/2) u'
    f0 = f3 T^2 / (s u'^2) = (a3/a1) p T / (s u'^2)   from  s u' = Gamma = f3 T^(3/2)/L,  L = f0 u'/T^(1/2)

(``f3 = a3 nu G`` with the G measured through f1, so the f0 points do not depend on a g0
form).  The last holds only where the flow is locally homogeneous (Q' = 0): a bin counts when
the diffusive term estimated from the local curvature of T, ``|a4 nu G T^(1/2) T''|``, is below
``homogeneous_tol`` times the production ``s u'``.  ``u'`` is the slope of a weighted straight
line through the bins within ``window`` of each bin; the standard errors of the points follow
from those of the bins (first order, bins taken as independent).

The parameters of the pluggable forms of :mod:`theory.model` (``G0Paper.nu_s``; any of
``F0Paper``'s ``coeff, nu_0, nu_c, exponent``) are fitted to the logarithms of the points with
``scipy.optimize.least_squares``; the standard errors come from the Jacobian, scaled up by the
reduced chi-square when that exceeds 1.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparison.bb.compare import compare_run
from comparison.measure.extract import extract_run
from dem.runfolder import RunFolder
from theory import solve_scene
from theory.inversion import closures
from theory.kit.errors import ParameterError, RunFolderError
from theory.kit.numfmt import num, to_json
from theory.model import F0Paper, G0Paper, Model
from theory.modelfile import spec_of

HOMOGENEOUS_TOL = 0.2   # |Q'| / (s u') below which a bin counts as locally homogeneous
WINDOW = 1.0            # half-width (in d) of the straight-line fits for u', T', T''


def _model(e, epsilon, nu_s, g0=None, f0=None):
    return Model(e, epsilon, nu_s, g0=g0, f0=f0)


@dataclass
class Points:
    """Measured constitutive points, one per bin (arrays), with standard errors."""

    nu: np.ndarray
    g0: np.ndarray
    g0_se: np.ndarray
    f2: np.ndarray
    f2_se: np.ndarray
    f0: np.ndarray
    f0_se: np.ndarray
    homogeneous: np.ndarray
    source: list = field(default_factory=list)

    def __add__(self, other: "Points") -> "Points":
        cat = {f.name: np.concatenate([getattr(self, f.name), getattr(other, f.name)])
               for f in dataclasses.fields(self) if f.name != "source"}
        return Points(**cat, source=self.source + other.source)

    @classmethod
    def from_state(cls, nu, T, p, s, dudy, *, e, epsilon, se=None, homogeneous=None, source=None) -> "Points":
        """Points from bin values of nu, T, p, s and u' (and their standard errors ``se``, a dict)."""
        nu, T, p, s, dudy = (np.asarray(a, dtype=float) for a in (nu, T, p, s, dudy))
        se = se or {}
        z = np.zeros_like(nu)
        r = {k: (np.asarray(se.get(k, z), dtype=float) / v) for k, v in
             (("nu", nu), ("T", T), ("p", p), ("s", s), ("dudy", dudy))}
        c = closures(nu, T, p, s, dudy, e, epsilon)
        g0, f2, f0 = c["g0"], c["f2"], c["f0"]
        g0_se = np.abs(g0) * np.sqrt(r["p"] ** 2 + (2 * r["nu"]) ** 2 + r["T"] ** 2)
        f2_se = np.abs(f2) * np.sqrt(r["s"] ** 2 + (0.5 * r["T"]) ** 2 + r["dudy"] ** 2)
        f0_se = np.abs(f0) * np.sqrt(r["p"] ** 2 + r["T"] ** 2 + r["s"] ** 2 + (2 * r["dudy"]) ** 2)
        hom = np.ones(nu.shape, dtype=bool) if homogeneous is None else np.asarray(homogeneous, dtype=bool)
        return cls(nu, g0, g0_se, f2, f2_se, f0, f0_se, hom, list(source or []))


def _local_fit(y, v, se, yc, window, degree):
    """Weighted polynomial fit of v(y) around yc; returns coefficients (value, slope[, curv]) and
    the slope's standard error."""
    m = np.abs(y - yc) <= window + 1e-12
    m &= np.isfinite(v) & np.isfinite(se) & (se > 0)
    if m.sum() < degree + 2:
        return None, math.nan
    x = y[m] - yc
    w = 1.0 / se[m]
    A = np.vander(x, degree + 1, increasing=True) * w[:, None]
    coef, *_ = np.linalg.lstsq(A, v[m] * w, rcond=None)
    cov = np.linalg.pinv(A.T @ A)
    return coef, math.sqrt(max(cov[1, 1], 0.0))


def measure(profiles, *, e, epsilon, y_bottom, y_top, core_margin=1.0, window=WINDOW,
            homogeneous_tol=HOMOGENEOUS_TOL, source="") -> Points:
    """Constitutive points from the core bins of DEM profiles (need the contact stress)."""
    profiles.check_stress()
    y = profiles.y
    e_ = profiles.edges
    core = (e_[:-1] >= y_bottom + core_margin) & (e_[1:] <= y_top - core_margin) & (profiles.nu > 0.05)
    u, u_se = profiles.u, profiles.se("u")
    T, T_se = profiles.T, profiles.se("T")
    m = _model(e, epsilon, 0.587)
    a1, a4 = m.a1, m.a4
    rows = {k: [] for k in ("nu", "T", "p", "s", "dudy", "nu_se", "T_se", "p_se", "s_se", "dudy_se", "hom")}
    for i in np.flatnonzero(core):
        cu, su = _local_fit(y[core], u[core], u_se[core], y[i], window, 1)
        cT, _ = _local_fit(y[core], T[core], T_se[core], y[i], max(window, 2 * profiles.bin_width), 2)
        if cu is None or cT is None or not cu[1] > 0:
            continue
        p, s = profiles.sigma_yy[i], -profiles.sigma_xy[i]
        if not (p > 0 and s > 0 and T[i] > 0):
            continue
        G = p / (a1 * profiles.nu[i] * T[i])
        qprime = abs(a4 * profiles.nu[i] * G * math.sqrt(T[i]) * 2 * cT[2])
        rows["hom"].append(qprime <= homogeneous_tol * s * cu[1])
        for k, v in (("nu", profiles.nu[i]), ("T", T[i]), ("p", p), ("s", s), ("dudy", cu[1]),
                     ("nu_se", profiles.se("nu")[i]), ("T_se", T_se[i]), ("p_se", profiles.se("sigma_yy")[i]),
                     ("s_se", profiles.se("sigma_xy")[i]), ("dudy_se", su)):
            rows[k].append(v)
    a = {k: np.array(v, dtype=float if k != "hom" else bool) for k, v in rows.items()}
    se = {k: a[k + "_se"] for k in ("nu", "T", "p", "s", "dudy")}
    return Points.from_state(a["nu"], a["T"], a["p"], a["s"], a["dudy"], e=e, epsilon=epsilon, se=se,
                             homogeneous=a["hom"], source=[source] * len(a["nu"]))


# ---------------------------------------------------------------------- fits
@dataclass
class Fit:
    """A fitted form: parameter values, standard errors, chi-square."""

    form: object
    names: list
    values: np.ndarray
    se: np.ndarray
    chi2_reduced: float
    n_points: int
    status: str

    def to_dict(self) -> dict:
        return {"form": type(self.form).__name__, "params": dict(zip(self.names, map(float, self.values))),
                "se": dict(zip(self.names, map(float, self.se))), "chi2_reduced": float(self.chi2_reduced),
                "n_points": self.n_points, "status": self.status}


def _least_squares(resid, x0, lower, upper, n_points):
    from scipy.optimize import least_squares

    r = least_squares(resid, x0, bounds=(lower, upper), x_scale="jac")
    dof = max(n_points - len(x0), 1)
    chi2 = float(np.sum(r.fun**2) / dof)
    J = r.jac
    try:
        cov = np.linalg.inv(J.T @ J) * max(chi2, 1.0)
        se = np.sqrt(np.diag(cov))
    except np.linalg.LinAlgError:
        se = np.full(len(x0), np.nan)
    status = "converged" if r.success else f"failed: {r.message}"
    return r.x, se, chi2, status


def fit_g0(points: Points, nu_s0: float = 0.587) -> Fit:
    """Fit ``G0Paper(nu_s)`` to the measured g0 points (in log)."""

    ok = np.isfinite(points.g0) & (points.g0 > 0) & (points.g0_se > 0)
    if ok.sum() < 2:
        raise ParameterError("points", int(ok.sum()), "need at least 2 valid g0 points to fit nu_s")
    nu, lg, w = points.nu[ok], np.log(points.g0[ok]), points.g0[ok] / points.g0_se[ok]
    lo = max(float(nu.max()) + 1e-4, 0.4 + 1e-6)

    def resid(x):
        return (np.log(G0Paper(float(x[0]))(nu)) - lg) * w

    x0 = [min(max(nu_s0, lo + 1e-3), 0.64 - 1e-4)]
    x, se, chi2, status = _least_squares(resid, x0, [lo], [0.64 - 1e-6], int(ok.sum()))
    return Fit(G0Paper(float(x[0])), ["nu_s"], x, se, chi2, int(ok.sum()), status)


F0_BOUNDS = {"coeff": (1e-3, 1e3), "nu_0": (0.0, 0.6), "nu_c": (0.58, 0.74), "exponent": (0.1, 5.0)}


def fit_f0(points: Points, model, names=("coeff",), start=None) -> Fit:
    """Fit the named parameters of ``F0Paper`` to the homogeneous f0 points (in log)."""

    for n in names:
        if n not in F0_BOUNDS:
            raise ParameterError("f0_params", n, f"must be among {', '.join(F0_BOUNDS)}")
    base = start or F0Paper()
    ok = points.homogeneous & np.isfinite(points.f0) & (points.f0 > 0) & (points.f0_se > 0)
    if ok.sum() < len(names) + 1:
        raise ParameterError("points", int(ok.sum()), f"need at least {len(names) + 1} homogeneous f0 points "
                             f"to fit {', '.join(names)}")
    nu, lf, w = points.nu[ok], np.log(points.f0[ok]), points.f0[ok] / points.f0_se[ok]
    lower = [F0_BOUNDS[n][0] for n in names]
    upper = [F0_BOUNDS[n][1] for n in names]
    if "nu_c" in names:
        lower[list(names).index("nu_c")] = max(lower[list(names).index("nu_c")], float(nu.max()) + 1e-3)

    def form(x):
        return dataclasses.replace(base, **{n: float(v) for n, v in zip(names, x)})

    def resid(x):
        with np.errstate(invalid="ignore", divide="ignore"):
            val = form(x)(nu, model)
        out = (np.log(np.where(val > 0, val, np.nan)) - lf) * w
        return np.where(np.isfinite(out), out, 1e6)

    x0 = [min(max(getattr(base, n), lo + 1e-6), hi - 1e-6) for n, lo, hi in zip(names, lower, upper)]
    x, se, chi2, status = _least_squares(resid, x0, lower, upper, int(ok.sum()))
    return Fit(form(x), list(names), x, se, chi2, int(ok.sum()), status)


# ---------------------------------------------------------------------- whole calibration
@dataclass
class Calibration:
    """Fitted g0 and f0 forms, the points, and the theory's distance to the DEM before and after."""

    points: Points
    g0_fit: Fit
    f0_fit: Fit | None
    model: object
    original: object = None
    before: list = field(default_factory=list)
    after: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"g0": self.g0_fit.to_dict(), "f0": self.f0_fit.to_dict() if self.f0_fit else None,
                "n_points": int(len(self.points.nu)), "n_homogeneous": int(self.points.homogeneous.sum()),
                "distance_before": self.before, "distance_after": self.after}

    def report(self) -> str:
        g = self.g0_fit
        lines = [f"g0 = G0Paper: nu_s = {g.values[0]:.5g} +- {g.se[0]:.2g} "
                 f"(chi2/dof {g.chi2_reduced:.3g}, {g.n_points} points)"]
        if self.f0_fit:
            f = self.f0_fit
            pars = ", ".join(f"{n} = {v:.5g} +- {s:.2g}" for n, v, s in zip(f.names, f.values, f.se))
            lines.append(f"f0 = F0Paper: {pars} (chi2/dof {f.chi2_reduced:.3g}, {f.n_points} points)")
        else:
            lines.append("f0: no fit (too few locally homogeneous bins)")
        if self.before:
            lines.append("")
            lines.append("| run | quantity | distance before | distance after | tolerance |")
            lines.append("|---|---|---|---|---|")
            for b, a in zip(self.before, self.after):
                for rb, ra in zip(b["rows"], a["rows"]):
                    lines.append(f"| {b['run']} | {rb['quantity']} | {num(rb['distance'], '+.3f')} | {num(ra['distance'], '+.3f')} | "
                                 f"{rb['tolerance']:g} |")
        return "\n".join(lines)

    def plot(self, axes=None, original=None):
        """g0, f2 and f0 against nu: measured points, fitted and original forms."""
        import matplotlib.pyplot as plt

        if axes is None:
            _, axes = plt.subplots(1, 3, figsize=(12, 3.8))
        P = self.points
        orig = original or self.original or _model(self.model.e, self.model.epsilon, 0.587)
        fitted = self.model
        top = min(float(np.nanmax(P.nu)) + 0.02, orig.nu_s - 2e-3, fitted.nu_s - 2e-3)
        nu = np.linspace(max(0.45, float(np.nanmin(P.nu)) - 0.02), top, 200)
        for ax, key, fn in ((axes[0], "g0", "g0"), (axes[1], "f2", "f2"), (axes[2], "f0", "f0")):
            m = P.homogeneous if key == "f0" else np.ones(len(P.nu), dtype=bool)
            ax.errorbar(P.nu[m], getattr(P, key)[m], yerr=getattr(P, key + "_se")[m], fmt="o", ms=3, capsize=2,
                        label="DEM bins")
            ax.plot(nu, getattr(orig, fn)(nu), "--", label="original form")
            ax.plot(nu, getattr(fitted, fn)(nu), "-", label="fitted form")
            ax.set_xlabel(r"$\nu$")
            ax.set_ylabel(key)
            ax.set_yscale("log")
            ax.legend(fontsize=7)
        return axes

    def write(self, out) -> list:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt


        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        axes = self.plot()
        axes[0].figure.tight_layout()
        axes[0].figure.savefig(out / "calibration.png", dpi=120, bbox_inches="tight")
        plt.close(axes[0].figure)
        (out / "calibration.md").write_text("# Calibration of g0 and f0\n\n" + self.report() + "\n")
        (out / "calibration.json").write_text(to_json(self.to_dict()) + "\n")
        return [str(out / n) for n in ("calibration.png", "calibration.md", "calibration.json")]


def calibrate_runs(runs, *, bin_width=0.5, f0_params=("coeff",), compare_after=True, **kw) -> Calibration:
    """Measure points in every run, fit g0 then f0, and re-solve the theory with the fitted forms."""


    folders = [RunFolder.open(r) for r in runs]
    scenes = [rf.scene for rf in folders]
    e, eps = scenes[0].e, scenes[0].epsilon
    for s in scenes[1:]:
        if (s.e, s.epsilon) != (e, eps):
            raise ParameterError("runs", None, "calibrate runs of one material (same e and epsilon) together")
    profs, points = [], None
    for rf in folders:
        prof = extract_run(rf, bin_width=bin_width, **kw)
        yb, yt = rf.y_walls
        if yb is None or yt is None:
            raise RunFolderError(rf.path, "summary.json lacks y_wall_bottom / y_wall_top")
        pts = measure(prof, e=e, epsilon=eps, y_bottom=yb, y_top=yt, source=str(rf.path))
        profs.append(prof)
        points = pts if points is None else points + pts
    g0 = fit_g0(points, scenes[0].nu_s)
    model = _model(e, eps, g0.form.nu_s, g0=g0.form)
    try:
        f0 = fit_f0(points, model, names=tuple(f0_params))
        model = _model(e, eps, g0.form.nu_s, g0=g0.form, f0=f0.form)
    except ParameterError:
        f0 = None
    cal = Calibration(points, g0, f0, model, original=_model(e, eps, scenes[0].nu_s))
    if compare_after:
        for rf, prof in zip(folders, profs):
            c0 = compare_run(rf, prof)
            sol = solve_scene(rf.scene, spec_of(model))
            name = str(rf.path.name)
            cal.before.append({"run": name, "rows": c0.rows})
            if sol.converged:
                c1 = compare_run(rf, prof, solution=sol)
                cal.after.append({"run": name, "rows": c1.rows})
            else:
                cal.after.append({"run": name, "rows": [dict(r, distance=math.nan) for r in c0.rows],
                                  "status": sol.status})
    return cal
