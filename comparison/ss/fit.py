"""Calibration of g0, f0 and f2 from homogeneous simple-shear DEM runs.

A run of ``case = "SS"`` (Lees-Edwards, no walls) is homogeneous, so the relations of Table I
hold exactly in it and each run gives one point of each closure (rho = d = 1, p the imposed
pressure, every quantity from the run's summary.json with its standard error)::

    g0 = p / (a1 nu^2 T)                          from  p = rho f1 T,        f1 = a1 nu^2 g0
    f2 = s / (T^(1/2) gamma_dot)                   from  s = rho d f2 T^(1/2) gamma_dot
    f0 = f3 T^2 / (s gamma_dot^2)                  from  s gamma_dot = Gamma = rho f3 T^(3/2)/L,
       = (a3/a1) p T / (s gamma_dot^2)                   L = f0 gamma_dot d^2 / T^(1/2)

with ``f3 = (a3/a1) f1`` and f1 measured as p/T, so the f0 points need no g0 form.  The f2
*ratio* ``(f2/f1)/(a2/a1) = (a1/a2) (s/p) T^(1/2)/gamma_dot`` compares f2 with Table I's
without a g0 form either: it is what the f2 form's ``r(nu)`` models (:func:`closures`, the one
inversion of Table I, also used on the core bins of BB runs by :mod:`comparison.bb.calibrate_bins`).

The parameters (at least ``nu_s`` of :class:`~theory.model.G0Paper` and ``coeff`` of
:class:`~theory.model.F0Paper`; optionally more of F0Paper's and the f2 form's: ``f2.scale``,
``f2.exponent`` (:class:`~theory.model.F2Power`), ``f2.cutoff`` (:class:`~theory.model.F2Cutoff`))
are fitted to the logarithms of the points by ``scipy.optimize.least_squares``, with each
run's true volume fraction a latent unknown (orthogonal-distance regression: nu is measured
with an error too, and g0 is steep near nu_s).  The measured nu, ln g0, ln f0 (and ln
f2-ratio) of one run share its nu, s/p, T, p and gamma_dot, so they are correlated; each run's
residuals are whitened with their covariance, propagated to first order from the run's
standard errors.  Standard errors, correlations and the covariance of the parameters come from
the Jacobian at the solution (not scaled by chi2; the report gives chi2/dof and says when the
forms do not fit).  Which parameters are freed by default is the rule of
:mod:`comparison.ss.calibrate`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from dem.runfolder import RunFolder
from theory.f2forms import F2Cutoff, F2Kinetic, F2Power
from theory.inversion import closures
from theory.kit.errors import ParameterError, RunFolderError
from theory.model import F0Paper, G0Paper, Model
from theory.simple_shear import at_inertial

#: the bars of the calibration's verdicts (comparison.ss.calibrate, its report)
BAR_RELATIVE, BAR_Z, HOLDOUT_RELATIVE = 0.03, 2.0, 0.03
#: Parameters the fit can free, with bounds; the minimal set is always free.  A free f2.exponent
#: makes the f2 form an F2Power, a free f2.cutoff an F2Cutoff (it needs f2.exponent), a free
#: f2.kinetic an F2Kinetic.
BOUNDS = {"g0.nu_s": (0.45, 0.64), "f0.coeff": (1e-3, 1e3), "f0.nu_0": (0.0, 0.58), "f0.nu_c": (0.58, 0.74),
          "f0.exponent": (0.1, 5.0), "f2.scale": (0.2, 5.0), "f2.exponent": (0.0, 1.0), "f2.cutoff": (1e-4, 0.2),
          "f2.kinetic": (0.0, 20.0)}
MINIMAL = ("g0.nu_s", "f0.coeff")
ALIASES = {"f2_scale": "f2.scale"}   # another spelling --free accepts
COVARIANCE_JITTER = 1e-9  # relative diagonal added to each run's covariance (inputs without error)
QUANTITIES = ("volume_fraction", "stress_ratio", "temperature", "pressure_measured", "shear_rate",
              "inertial_number")


# ---------------------------------------------------------------------- runs
@dataclass
class SSRun:
    """What calibration needs of one homogeneous run: means and standard errors, material, identity."""

    path: str
    name: str
    e: float
    epsilon: float
    nu_s: float
    mu: float | None
    values: dict          # quantity -> mean
    se: dict              # quantity -> standard error
    scene_hash: str = ""
    regime_ok: bool = True
    regime: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)

    @property
    def I(self) -> float:
        return self.values["inertial_number"]


def run_case(path) -> str:
    """The case of a finished run folder ("SS", "BB", ...), from its scene.toml; a folder that is
    not a finished run (:class:`dem.runfolder.RunFolder`) is a RunFolderError."""
    rf = RunFolder(path)
    rf.summary  # noqa: B018 - raises when it is not a finished run
    return rf.scene.case


def read_ss_run(path) -> SSRun:
    """One finished SS run folder (summary.json with the homogeneous quantities)."""
    rf = RunFolder(path)
    path, s, scene = rf.path, rf.summary, rf.scene
    values, se = {}, {}
    for q in QUANTITIES:
        entry = s.get(q)
        if not isinstance(entry, dict) or "mean" not in entry:
            raise RunFolderError(path, f"summary.json lacks {q} {{mean, se}}: not a homogeneous (SS) run")
        m, e = entry.get("mean"), entry.get("se", 0.0)
        if m is None or not math.isfinite(float(m)) or float(m) <= 0:
            raise RunFolderError(path, f"summary.json's {q} mean is {m!r}; need a finite number > 0")
        values[q] = float(m)
        se[q] = float(e) if e is not None and math.isfinite(float(e)) else math.inf
    regime = s.get("regime") or {}
    ok = (regime.get("homogeneous_simple_shear", True) is not False and regime.get("in_theory_regime", True) is not False
          and not regime.get("banded", False) and not regime.get("crystallised", False))
    return SSRun(str(path), path.name, scene.e, scene.epsilon, scene.nu_s, scene.mu, values, se,
                 str(s.get("scene_hash", "")), bool(ok), regime, dict(s.get("versions") or {}))


# ---------------------------------------------------------------------- points
@dataclass
class SSPoints:
    """Measured closures of each run (arrays in run order) and the log-inputs' standard errors."""

    nu: np.ndarray
    nu_se: np.ndarray
    g0: np.ndarray
    f0: np.ndarray
    f2: np.ndarray
    f2_ratio: np.ndarray
    log_se: np.ndarray        # (n, 4): relative errors of s/p, T, p, gamma_dot
    g0_se: np.ndarray = None
    f0_se: np.ndarray = None
    f2_se: np.ndarray = None
    f2_ratio_se: np.ndarray = None

    @classmethod
    def from_runs(cls, runs, e: float, epsilon: float) -> "SSPoints":
        get = lambda q: np.array([r.values[q] for r in runs])          # noqa: E731
        sig = lambda q: np.array([r.se[q] for r in runs])             # noqa: E731
        nu, sr, T, p, rate = (get(q) for q in ("volume_fraction", "stress_ratio", "temperature",
                                               "pressure_measured", "shear_rate"))
        c = closures(nu, T, p, sr * p, rate, e, epsilon)
        g0, f0, f2, ratio = c["g0"], c["f0"], c["f2"], c["f2_ratio"]
        rel = np.column_stack([sig(q) / get(q) for q in ("stress_ratio", "temperature", "pressure_measured",
                                                          "shear_rate")])
        nu_se = sig("volume_fraction")
        rs, rT, rp, rg = rel.T
        pts = cls(nu, nu_se, g0, f0, f2, ratio, rel)
        # each point's own error (nu's error enters g0 through its nu^2 only; the fit adds the slope)
        pts.g0_se = g0 * np.sqrt(rp**2 + rT**2 + (2 * nu_se / nu) ** 2)
        pts.f0_se = f0 * np.sqrt(rT**2 + rs**2 + (2 * rg) ** 2)
        pts.f2_se = f2 * np.sqrt(rs**2 + rp**2 + (0.5 * rT) ** 2 + rg**2)
        pts.f2_ratio_se = ratio * np.sqrt(rs**2 + (0.5 * rT) ** 2 + rg**2)
        return pts


# ---------------------------------------------------------------------- the fit
@dataclass
class SSFit:
    names: list
    values: np.ndarray
    se: np.ndarray
    correlation: np.ndarray
    chi2: float
    dof: int
    status: str
    model: object
    iterations: int = 0

    @property
    def chi2_reduced(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def covariance(self) -> np.ndarray:
        return self.correlation * np.outer(self.se, self.se)

    def to_dict(self) -> dict:
        return {"parameters": list(self.names), "values": [float(v) for v in self.values],
                "se": [float(v) for v in self.se], "correlation": [[float(x) for x in row] for row in self.correlation],
                "covariance": [[float(x) for x in row] for row in self.covariance],
                "forms": {"g0": type(self.model.g0_form).__name__, "f0": type(self.model.f0_form).__name__,
                          "f2": type(self.model.f2_form).__name__},
                "chi2": float(self.chi2), "dof": int(self.dof), "chi2_reduced": float(self.chi2_reduced),
                "status": self.status}


def parameter_names(free) -> list:
    """The minimal set and the ``free`` extras (aliases resolved), checked against BOUNDS."""
    names = list(MINIMAL)
    for f in free:
        f = ALIASES.get(f, f)
        if f not in BOUNDS:
            raise ParameterError("--free", f, f"must be among {', '.join(k for k in BOUNDS if k not in MINIMAL)}")
        if f not in names:
            names.append(f)
    if "f2.cutoff" in names and "f2.exponent" not in names:
        raise ParameterError("--free", "f2.cutoff",
                             "needs f2.exponent free too (without an exponent the cutoff does nothing)")
    if "f2.cutoff" in names and "f2.kinetic" in names:
        raise ParameterError("--free", "f2.kinetic", "is a parameter of F2Kinetic, f2.cutoff one of F2Cutoff: free one")
    return names


def f2_form_for(names, base_form):
    """The f2 form a fit of ``names`` uses: F2Cutoff when f2.cutoff is named, F2Kinetic when
    f2.kinetic is, F2Power when f2.exponent is, else ``base_form`` (F2Scale by default); the
    base's parameters carried over."""

    kind = (F2Cutoff if "f2.cutoff" in names else F2Kinetic if "f2.kinetic" in names
            else F2Power if "f2.exponent" in names else None)
    if kind is None or type(base_form) is kind:
        return base_form
    kw = {"scale": base_form.scale, "exponent": getattr(base_form, "exponent", 0.0)}
    if kind is F2Cutoff:
        kw["cutoff"] = F2Cutoff.cutoff
    if kind is F2Kinetic:
        kw["kinetic"] = getattr(base_form, "kinetic", 0.0)
    return kind(**kw)


def build_model(e, epsilon, names, x, base=None):
    """The Model with the named parameters set to x (others from ``base``, default the paper's)."""

    base = base or Model(e, epsilon, 0.587)
    kv = dict(zip(names, map(float, x)))
    g0 = G0Paper(kv.get("g0.nu_s", base.nu_s))
    f0 = dataclasses.replace(base.f0_form if isinstance(base.f0_form, F0Paper) else F0Paper(),
                             **{k[3:]: v for k, v in kv.items() if k.startswith("f0.")})
    f2 = dataclasses.replace(f2_form_for(names, base.f2_form), **{k[3:]: v for k, v in kv.items() if k.startswith("f2.")})
    return Model(e, epsilon, g0.nu_s, g0=g0, f0=f0, f2=f2)


def _start_value(base, name):
    """The starting value of a parameter in the model ``base`` (its f2 form upgraded as named)."""
    if name == "g0.nu_s":
        return base.nu_s
    form = base.f0_form if name.startswith("f0.") else base.f2_form
    return getattr(f2_form_for([name], form) if name.startswith("f2.") else form, name[3:])


def _log_forms(model, nu):
    """ln g0, d ln g0/dnu, ln f0, d ln f0/dnu of a model's forms at nu."""
    g, g1, _ = model.g0_form.derivatives(nu, order=1) if "order" in model._g0_takes else model.g0_form.derivatives(nu)
    f, f1 = model.f0_form.derivatives(nu, model)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.log(g), g1 / g, np.log(f), f1 / f


def _whiteners(pts: SSPoints, with_f2: bool):
    """Per run, the inverse Cholesky factor of the covariance of its measured (nu, ln g0, ln f0
    [, ln f2-ratio]), propagated to first order from the errors of nu, s/p, T, p, gamma_dot."""
    n = len(pts.nu)
    k = 4 if with_f2 else 3
    out = np.empty((n, k, k))
    for i in range(n):
        sig = np.array([pts.nu_se[i], *pts.log_se[i]])     # nu, ln s/p, ln T, ln p, ln gamma_dot
        A = [[1.0, 0.0, 0.0, 0.0, 0.0],                      # nu
             [-2.0 / pts.nu[i], 0.0, -1.0, 1.0, 0.0],         # ln g0 = ln p - ln a1 - 2 ln nu - ln T
             [0.0, -1.0, 1.0, 0.0, -2.0]]                     # ln f0 = ln(a3/a1) + ln T - ln(s/p) - 2 ln gamma_dot
        if with_f2:
            A.append([0.0, 1.0, 0.5, 0.0, -1.0])             # ln ratio = ln(a1/a2) + ln(s/p) + ln T/2 - ln gamma_dot
        A = np.array(A)
        C = (A * sig**2) @ A.T
        if not np.all(np.isfinite(C)):
            raise ParameterError("runs", None, "a run has an infinite standard error; it cannot be weighted")
        C += np.diag(np.maximum(np.diag(C), 1e-300)) * COVARIANCE_JITTER  # an exact input (gamma_dot, p) may leave C singular
        try:
            out[i] = np.linalg.inv(np.linalg.cholesky(C))
        except np.linalg.LinAlgError:
            raise ParameterError("runs", None, "a run's standard errors are zero: the fit needs errors of nu, "
                                 "s/p and T") from None
    return out


def fit(pts: SSPoints, e: float, epsilon: float, free=(), start=None, f2_residuals: bool = False) -> SSFit:
    """Fit g0.nu_s and f0.coeff (and the ``free`` extras) to the points of the fitted runs.

    The true volume fraction of each run is a latent unknown, ``nu_i = nu_s - exp(t_i)`` (always
    below the divergence, whatever the measured nu), fitted with the parameters: the residuals
    of run i are its measured (nu, ln g0, ln f0[, ln f2-ratio]) less the forms at nu_i, whitened
    with their covariance (orthogonal-distance regression in the errors of every measured input).
    The f2-ratio residuals (ln of the measured ratio less ln r of the f2 form at nu_i) enter when
    an f2 parameter is free, or (against a fixed f2 form, to compare chi2 with a fit that frees
    one) with ``f2_residuals``.
    """
    from scipy.optimize import least_squares

    names = parameter_names(free)
    with_f2 = any(q.startswith("f2.") for q in names) or f2_residuals
    n, k = len(pts.nu), len(names)
    n_res = n * (4 if with_f2 else 3)
    if n_res - n <= k:
        raise ParameterError("runs", n, f"need more runs to fit {k} parameters ({', '.join(names)})")
    base = start or build_model(e, epsilon, [], [])
    lower = np.array([BOUNDS[q][0] for q in names], dtype=float)
    upper = np.array([BOUNDS[q][1] for q in names], dtype=float)
    x0 = np.array([_start_value(base, q) for q in names], dtype=float)
    x0[0] = max(x0[0], min(float(pts.nu.max()) + 2e-3, upper[0] - 1e-3))
    x0 = np.clip(x0, lower + 1e-6 * (upper - lower), upper - 1e-6 * (upper - lower))
    t0 = np.log(np.maximum(x0[0] - pts.nu, 1e-4))
    W = _whiteners(pts, with_f2)
    meas = [pts.nu, np.log(pts.g0), np.log(pts.f0)] + ([np.log(pts.f2_ratio)] if with_f2 else [])
    meas = np.column_stack(meas)

    def resid(z):
        x, t = z[:k], z[k:]
        m = build_model(e, epsilon, names, x, base)
        gap = np.exp(t)
        nu = m.nu_s - gap
        with np.errstate(all="ignore"):
            g = m.g0_form.derivatives(nu, x=gap, order=1)[0] if "x" in m._g0_takes else m.g0(nu)
            cols = [nu, np.log(g), np.log(m.f0(nu))]
            if with_f2:
                cols.append(np.log(m.f2_ratio(nu, gap)[0]) * np.ones(n))
        r = np.einsum("nij,nj->ni", W, meas - np.column_stack(cols)).ravel()
        return np.where(np.isfinite(r), r, 1e6)

    lo = np.concatenate([lower, np.full(n, -40.0)])
    hi = np.concatenate([upper, np.full(n, math.log(0.6))])
    result = least_squares(resid, np.concatenate([x0, np.clip(t0, -39.0, math.log(0.6) - 1e-6)]), bounds=(lo, hi),
                           x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    J = result.jac
    try:
        cov = np.linalg.inv(J.T @ J)[:k, :k]
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.nan)
    se = np.sqrt(np.abs(np.diag(cov)))
    x = result.x[:k]
    chi2 = float(np.sum(result.fun**2))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    at_bound = [q for q, v, a, b in zip(names, x, lower, upper) if min(v - a, b - v) < 1e-6 * (b - a)]
    status = "converged" if result.success else f"failed: {result.message}"
    if at_bound:
        status += f" (at a bound: {', '.join(at_bound)})"
    return SSFit(names, x, se, corr, chi2, n_res - n - k, status, build_model(e, epsilon, names, x, base),
                 int(result.nfev))


# ---------------------------------------------------------------------- predictions
def predict(model, runs) -> dict:
    """The homogeneous theory at each run's I: nu, s/p, T (arrays)."""

    return at_inertial([r.I for r in runs], model)


def prediction_se(fit_: SSFit, e, epsilon, runs) -> dict:
    """Standard errors of the fitted theory's nu and s/p at each run's I, from the parameters'
    covariance (central differences in each parameter)."""
    cov = fit_.correlation * np.outer(fit_.se, fit_.se)
    base = fit_.model
    J = {"nu": [], "stress_ratio": []}
    for k, (v, s) in enumerate(zip(fit_.values, fit_.se)):
        h = 0.1 * s if s > 0 and math.isfinite(s) else 1e-6
        xs = []
        for sign in (+1, -1):
            x = np.array(fit_.values, dtype=float)
            x[k] = v + sign * h
            try:
                xs.append(predict(build_model(e, epsilon, fit_.names, x, base), runs))
            except Exception:  # noqa: BLE001 - a step outside the forms' domain: no error estimate
                xs.append(None)
        for q in J:
            J[q].append((xs[0][q] - xs[1][q]) / (2 * h) if all(xs) else np.full(len(runs), np.nan))
    return {q: np.sqrt(np.einsum("kn,kl,ln->n", np.array(J[q]), cov, np.array(J[q]))) for q in J}


def distances(pred: dict, runs) -> list:
    """Per run: the theory's relative distance from the DEM in s/p, nu and T, and in DEM errors."""
    rows = []
    for i, r in enumerate(runs):
        row = {"run": r.name, "I": r.I}
        for key, q in (("stress_ratio", "stress_ratio"), ("nu", "volume_fraction"), ("temperature", "temperature")):
            th, dem, se = float(pred[key][i]), r.values[q], r.se[q]
            row[key] = {"theory": th, "dem": dem, "dem_se": se, "relative": th / dem - 1.0,
                        "z": (th - dem) / se if se > 0 else math.inf}
        rows.append(row)
    return rows


def deviations(pts: SSPoints, model) -> dict:
    """Each measured closure against the model's forms, as (measured/form - 1) and in its own
    standard error, at each run's best volume fraction under these forms (the latent nu of the
    fit, found run by run: a measured nu can lie above a fitted nu_s)."""
    from scipy.optimize import least_squares

    W = _whiteners(pts, True)
    n = len(pts.nu)
    meas = np.column_stack([pts.nu, np.log(pts.g0), np.log(pts.f0), np.log(pts.f2_ratio)])
    out = {k: {"relative": np.full(n, np.nan), "z": np.full(n, np.nan)} for k in ("g0", "f0", "f2", "nu")}
    out["nu_best"] = np.full(n, np.nan)
    for i in range(n):
        C = np.linalg.inv(W[i].T @ W[i])     # the covariance back from its whitener

        def forms(t):
            gap = math.exp(t)
            nu = model.nu_s - gap
            with np.errstate(all="ignore"):
                g = model.g0_form.derivatives(np.array([nu]), x=np.array([gap]), order=1)[0][0] \
                    if "x" in model._g0_takes else model.g0(np.array([nu]))[0]
                lr = math.log(model.f2_ratio(np.array([nu]), np.array([gap]))[0][0])
                return np.array([nu, math.log(g), math.log(model.f0(np.array([nu]))[0]), lr])

        def resid(t):
            r = W[i] @ (meas[i] - forms(t[0]))
            return np.where(np.isfinite(r), r, 1e6)

        t0 = math.log(max(model.nu_s - pts.nu[i], 1e-4))
        best = least_squares(resid, [min(t0, math.log(0.6) - 1e-6)], bounds=([-40.0], [math.log(0.6)]))
        d = meas[i] - forms(best.x[0])
        sig = np.sqrt(np.diag(C))
        for j, key in enumerate(("nu", "g0", "f0", "f2")):
            out[key]["z"][i] = d[j] / sig[j]
            out[key]["relative"][i] = d[j] if key == "nu" else math.expm1(d[j])
        out["nu_best"][i] = model.nu_s - math.exp(best.x[0])
    out["shares"] = shares(model, out)
    return out


def shares(model, dev) -> dict:
    """First-order shares of g0, f0 and f2 in the theory's miss of s/p and nu at each run's I.

    With s/p = (a2 r/a1)(a3/(a2 r f0))^(1/3) and I = (a3/(a2 r f0))^(1/3)/f1^(1/2) (f2 = r a2 nu^2 g0),
    a form that differs from the measured function by d = ln(form/measured) moves, at fixed nu,
    ln(s/p) by (2/3) d_f2 - (1/3) d_f0 and ln I by -(1/3)(d_f2 + d_f0) - (1/2) d_g0; at the run's
    I the theory's nu then moves by -(that change of ln I)/(d ln I/d nu) and its s/p with it.
    Returns, for "stress_ratio" (changes of ln s/p) and "nu" (absolute), each function's share.
    """
    nu = dev["nu_best"]
    h = 1e-6
    with np.errstate(all="ignore"):
        r0, i0 = model.simple_shear(nu)
        r1, i1 = model.simple_shear(nu - h)
    dlr = (np.log(r0) - np.log(r1)) / h           # d ln(s/p)/d nu
    dli = (np.log(i0) - np.log(i1)) / h           # d ln I/d nu (< 0)
    d = {k: -np.log1p(dev[k]["relative"]) for k in ("g0", "f0", "f2")}   # ln(form/measured)
    dnu = {"g0": 0.5 * d["g0"] / dli, "f0": d["f0"] / (3 * dli), "f2": d["f2"] / (3 * dli)}
    direct = {"g0": 0.0, "f0": -d["f0"] / 3, "f2": 2 * d["f2"] / 3}
    return {"stress_ratio": {k: direct[k] + dlr * dnu[k] for k in d}, "nu": dnu}


def within_bar(row, tol=0.03, z=2.0) -> bool:
    """The calibration's bar for one run: s/p and nu within 3 % or within 2 DEM standard errors."""
    return all(abs(row[q]["relative"]) <= tol or abs(row[q]["z"]) <= z for q in ("stress_ratio", "nu"))
