"""``shearband calibrate`` on homogeneous (SS) runs: the fit, the choice of parameters, the
verdicts, model.toml and the report.

:func:`calibrate_homogeneous` reads the runs, fits (:mod:`comparison.ss.fit`; the measured
f2 ratio is always among the residuals, so chi2 says how well f2 is modelled too), predicts
every run (fitted and held out) with the paper's forms and with the fitted ones, and measures
against the bar: s/p and nu within 3 % (or 2 DEM standard errors) at every I used, held-out
I within 3 %.  :meth:`SSCalibration.write` writes ``model.toml`` (read back by ``--model``),
``calibration.md``, ``calibration.png`` and ``calibration.json``.

Which parameters the data demand (the default, no ``--free``), by this rule (:func:`select`):

1. Start from the minimal set (g0.nu_s, f0.coeff; f2 Table I's).
2. Each round, free each candidate set of :data:`CANDIDATES` (less what is chosen) on top of the
   chosen set: a further f0 parameter, an f2 form's set (f2.exponent makes f2 an F2Power,
   f2.cutoff an F2Cutoff and needs f2.exponent, f2.kinetic an F2Kinetic), or an f2 form's set
   with an f0 parameter.  A candidate of k parameters *passes* when chi2 falls by more than
   :func:`chi2_drop` (k) (:data:`~theory.uncertainty.CHI2_DROP` for one, the same significance
   for more) and the held-out error does not rise; of those that pass, the most significant
   fall of chi2 (the smallest chance of a fall as large by noise, :func:`log_chance`) is kept.
   Stop when none passes.
3. The held-out error (:func:`prediction_error`: the RMS of the relative errors of s/p and nu at
   the runs' I) is that of every out-of-sample prediction (:func:`heldout_rows`): each fitted run
   predicted by a refit without it (leave-one-out) and the ``--holdout`` runs predicted by the
   fit.  Not the held-out runs alone: one or two runs decide by chance (an I where Table I's f2
   happens to be right favours whatever leaves f2 alone).

Then the chosen model is compared with the paper's forms (G0Paper at the scene's nu_s, F0Paper's
defaults, F2Scale(1)) on the fitted runs and on the held-out ones (leave-one-out when none are
given): if it predicts either set worse (a larger :func:`prediction_error`), the paper's forms are
written to model.toml and the report says so.  An explicit ``--free`` fixes the set (no
selection); the comparison with the paper's forms applies to it too.
"""

from __future__ import annotations

import datetime
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparison.ss import fit as hom
from comparison.ss.fit import BAR_RELATIVE, BAR_Z, HOLDOUT_RELATIVE  # noqa: F401 - the verdicts' bars
from comparison.ss.report import figure, markdown
from theory import modelfile
from theory.kit.errors import ParameterError
from theory.kit.files import atomic_write, make_folder
from theory.kit.numfmt import to_json
from theory.kit.provenance import versions
from theory.model import Model
from theory.uncertainty import CHI2_DROP

#: Each further f0 parameter the selection may free.
F0_CANDIDATES = (("f0.exponent",), ("f0.nu_c",), ("f0.nu_0",))
#: The f2 forms' parameter sets (F2Scale's scale, F2Power's, F2Cutoff's and F2Kinetic's).
F2_CANDIDATES = (("f2.scale",), ("f2.exponent",), ("f2.scale", "f2.exponent"), ("f2.exponent", "f2.cutoff"),
                 ("f2.scale", "f2.exponent", "f2.cutoff"), ("f2.kinetic",), ("f2.exponent", "f2.kinetic"),
                 ("f2.scale", "f2.exponent", "f2.kinetic"))
#: Parameter sets the selection may add to the minimal set, in the order they are tried: an f0
#: parameter, an f2 form, and an f2 form with an f0 parameter together.  f2 and f0 trade off in
#: s/p (f2 sets the stress at a given temperature, f0 the dissipation that sets the temperature), so
#: the data may demand both where neither alone lowers the held-out error: at mu = 0.1 (the
#: 1000-sphere set of docs/findings.md) f2.scale + f2.exponent alone raise it from 2.1 to 4.3 %,
#: f0.nu_c alone to 5.0 %, and the three together lower it to 1.2 %, with chi2/dof 5.3 against 106
#: for the set chosen without them.
CANDIDATES = F0_CANDIDATES + F2_CANDIDATES + tuple(f2 + f0 for f2 in F2_CANDIDATES for f0 in F0_CANDIDATES)


def chi2_drop(k: int) -> float:
    """The fall of chi2 that k more parameters must beat: CHI2_DROP for one, and for k the
    point of chi2 with k degrees of freedom at the same significance."""
    from scipy.stats import chi2

    return CHI2_DROP if k == 1 else float(chi2.ppf(chi2.cdf(CHI2_DROP, 1), k))


def prediction_error(rows) -> dict:
    """RMS over runs of the relative errors (theory/DEM - 1) in s/p and in nu, and of both
    together (``combined``: the RMS over runs and the two quantities, the one number the
    selection and the comparison with the paper's forms use); inf where a run is not predicted."""
    if not rows:
        return {"stress_ratio": math.nan, "nu": math.nan, "combined": math.nan, "n": 0}
    d = np.array([[r["stress_ratio"]["relative"], r["nu"]["relative"]] for r in rows], dtype=float)
    if not np.all(np.isfinite(d)):
        return {"stress_ratio": math.inf, "nu": math.inf, "combined": math.inf, "n": len(rows)}
    rms = np.sqrt(np.mean(d**2, axis=0))
    return {"stress_ratio": float(rms[0]), "nu": float(rms[1]), "combined": float(math.sqrt(np.mean(d**2))),
            "n": len(rows)}


def _fit(runs, e, eps, names, start=None):
    return hom.fit(hom.SSPoints.from_runs(runs, e, eps), e, eps, free=tuple(names[2:]), start=start,
                   f2_residuals=True)


def heldout_rows(names, fitted, fit_runs, hold_runs, e, eps) -> list:
    """Distances of the out-of-sample predictions of a fit of ``names``: each fitted run predicted
    by a refit without it (leave-one-out), and the ``hold_runs`` predicted by ``fitted``; [] where
    too few runs are left to refit."""
    rows = hom.distances(_safe_predict(fitted.model, hold_runs), hold_runs) if hold_runs else []
    for i, r in enumerate(fit_runs):
        rest = fit_runs[:i] + fit_runs[i + 1:]
        try:
            g = _fit(rest, e, eps, names, start=fitted.model)
        except ParameterError:          # too few runs left to fit this set
            return []
        rows += hom.distances(_safe_predict(g.model, [r]), [r])
    return rows


def _loo_error(names, fitted, fit_runs, e, eps) -> dict:
    """prediction_error of leave-one-out over the fitted runs alone."""
    return prediction_error(heldout_rows(names, fitted, fit_runs, [], e, eps))


def log_chance(drop: float, k: int) -> float:
    """ln P(chi2_k > drop): the chance of a fall of chi2 this large from k parameters the data do
    not need.  scipy's logsf is -inf beyond a fall of about 1500; there the leading terms of the
    asymptotic series of the upper incomplete gamma function, ln Gamma(k/2, x) ~ (k/2 - 1) ln x
    - x + ln(1 + (k/2 - 1)/x) at x = drop/2, keep falls of different k comparable (for the same
    fall, fewer parameters are the more significant)."""
    from scipy.stats import chi2

    drop = max(float(drop), 0.0)
    value = float(chi2.logsf(drop, k))
    if math.isfinite(value):
        return value
    x, a = 0.5 * drop, 0.5 * k
    return (a - 1.0) * math.log(x) - x + math.log1p((a - 1.0) / x) - math.lgamma(a)


def _trial(names, added, base_fit, fit_runs, hold_runs, e, eps, base_err):
    """Free ``added`` on top of ``base_fit`` (of ``names``): its fit, fall of chi2, significance
    and held-out error."""
    label = " + ".join(added)
    try:
        g = _fit(fit_runs, e, eps, names + list(added), start=base_fit.model)
    except ParameterError as exc:
        return {"parameter": label, "added": list(added), "chi2": math.nan, "drop": math.nan, "passes": False,
                "note": str(exc)}
    drop = base_fit.chi2 - g.chi2
    need = chi2_drop(len(added))
    err = {"combined": math.nan}
    if drop > need:   # the held-out error only where chi2 asks for the parameters (leave-one-out costs n fits)
        err = prediction_error(heldout_rows(g.names, g, fit_runs, hold_runs, e, eps))
    idx = [g.names.index(c) for c in added]
    return {"parameter": label, "added": list(added), "value": [float(g.values[i]) for i in idx],
            "se": [float(g.se[i]) for i in idx], "chi2": g.chi2, "chi2_before": base_fit.chi2, "drop": drop,
            "drop_needed": need, "log_chance": log_chance(drop, len(added)),
            "heldout_before": base_err["combined"], "heldout": err["combined"],
            "passes": bool(drop > need and err["combined"] <= base_err["combined"]), "demanded": bool(drop > need),
            "status": g.status, "fit": g, "error": err}


def _candidates(names):
    """The candidate sets less what is chosen (none empty, none twice; a cutoff only with an
    exponent; a cutoff and a kinetic part, of two forms, never together)."""
    out = []
    for c in CANDIDATES:
        added = tuple(q for q in c if q not in names)
        both = {*names, *c}
        if (added and added not in out and ("f2.cutoff" not in c or "f2.exponent" in c)
                and not {"f2.cutoff", "f2.kinetic"} <= both):
            out.append(added)
    return out


def select(fit_runs, hold_runs, e, eps, free=None):
    """The fit of the parameters the data demand (the rule of the module docstring), or of
    MINIMAL + ``free`` when given.  Returns (fit, its held-out :func:`prediction_error`, rounds):
    each round a list of trials, dicts of parameter, value, se, chi2, drop (of chi2), heldout
    (the combined error), passes, and kept for the one kept."""
    names = hom.parameter_names(free or ())
    current = _fit(fit_runs, e, eps, names)
    err = prediction_error(heldout_rows(names, current, fit_runs, hold_runs, e, eps))
    rounds = []
    while True:
        trials = [_trial(names, c, current, fit_runs, hold_runs, e, eps, err) for c in _candidates(names)]
        rounds.append(trials)
        passing = [t for t in trials if t["passes"]]
        if free is not None or not passing:
            break
        best = min(passing, key=lambda t: (t["log_chance"], -t["drop"]))
        best["kept"] = True
        names, current, err = names + best["added"], best["fit"], best["error"]
    return current, err, rounds


@dataclass
class SSCalibration:
    runs: list                    # fitted runs
    holdout: list
    excluded: list
    points: object                # SSPoints of runs + holdout (in that order)
    fit: object
    paper: object                 # Model with the paper's forms
    before: list
    after: list
    after_se: dict
    extras: list
    deviations: dict                              # hom.deviations of the returned model (the verdicts' shares)
    free: tuple | None = None                       # the set given (--free), or None: chosen by the rule
    rounds: list = field(default_factory=list)      # the selection's trials, round by round
    errors: dict = field(default_factory=dict)      # prediction_error of paper and fit, fitted and held-out runs
    paper_kept: list = field(default_factory=list)  # the sets the fit predicts worse than the paper's forms
    heldout_mode: str = "holdout"
    fit_deviations: dict | None = None              # ... of the fitted model, where that is not the one returned
    bb_rows: list = field(default_factory=list)

    @property
    def model(self):
        """The model calibrate returns (model.toml): the fit's, or the paper's forms where the fit
        predicts the fitted or the held-out runs worse."""
        return self.paper if self.paper_kept else self.fit.model

    @property
    def result(self) -> list:
        """Distances of the returned model from every run (fitted, then held out)."""
        return self.before if self.paper_kept else self.after

    def decision(self) -> str:
        """One line: which forms model.toml holds, and why."""
        f = self.fit
        fitted = ", ".join(f"{n} = {x:.5g} ± {e:.2g}" for n, x, e in zip(f.names, f.values, f.se))
        e = self.errors
        def pair(k):
            return f"{100 * e['fit'][k]['combined']:.2f} % against {100 * e['paper'][k]['combined']:.2f} %"
        held = "held-out" if self.heldout_mode == "holdout" else "leave-one-out"
        if self.paper_kept:
            return (f"kept the paper's forms: the fit ({fitted}; {type(f.model.f2_form).__name__} f2) predicts the "
                    + " and the ".join("fitted" if k == "fitted" else held for k in self.paper_kept)
                    + " runs worse (RMS relative error of s/p and nu " + "; ".join(pair(k) for k in self.paper_kept)
                    + ")")
        return (f"fitted {fitted}; f2 {f.model.f2_form!r}; RMS relative error of s/p and nu {pair('fitted')} "
                f"(paper's forms) on the fitted runs, {pair('heldout')} {held}")

    # ------------------------------------------------------------------ verdicts
    @property
    def fit_nu(self):
        """Each run's volume fraction under the fitted forms (the latent nu of the fit)."""
        return (self.fit_deviations if self.paper_kept else self.deviations)["nu_best"]

    @property
    def all_runs(self):
        return self.runs + self.holdout

    def verdicts(self, of: str = "result") -> dict:
        """The bar at every run, and the causes of the misses, of the model returned (``of =
        "result"``) or of the fitted one (``"fit"``)."""
        n = len(self.runs)
        rows = self.result if of == "result" else self.after
        dev = self.deviations if of == "result" or not self.paper_kept else self.fit_deviations
        fitted_ok = [hom.within_bar(r, BAR_RELATIVE, BAR_Z) for r in rows[:n]]
        hold_ok = [all(abs(r[q]["relative"]) <= HOLDOUT_RELATIVE for q in ("stress_ratio", "nu"))
                   for r in rows[n:]]
        causes = []
        for i, r in enumerate(rows):
            ok = fitted_ok[i] if i < n else hold_ok[i - n]
            if not ok:
                z = {k: float(dev[k]["z"][i]) for k in ("g0", "f0", "f2")}
                sh = dev["shares"]
                share = {q: {k: float(sh[q][k][i]) for k in z} for q in ("stress_ratio", "nu")}
                # the quantity that misses most (against the 3 % bar), and the function with the largest share in it
                worst_q = max(("stress_ratio", "nu"), key=lambda q: abs(r[q]["relative"]))
                cause = max(z, key=lambda k: abs(share[worst_q][k]))
                causes.append({"run": r["run"], "I": r["I"], "cause": cause, "quantity": worst_q,
                               "miss": float(r[worst_q]["relative"]), "z": z, "shares": share})
        held = _ranges([r["I"] for r in rows[:n]], fitted_ok)
        return {"fitted_within_bar": fitted_ok, "holdout_within_3pct": hold_ok,
                "met": bool(all(fitted_ok) and all(hold_ok) and n > 0),
                "I_ranges_within_bar": held, "misses": causes}

    # ------------------------------------------------------------------ outputs
    def model_mapping(self, walls: dict | None = None) -> dict:
        """model.toml's mapping; ``walls`` its ``[walls]`` table (a wall law fitted beside, or None)."""

        m = self.model
        f = self.fit
        lammps = sorted({r.versions.get("lammps", "") for r in self.all_runs} - {""})
        runs = [{"name": r.name, "path": r.path, "case": "SS", "scene_hash": r.scene_hash, "role": role,
                 "I": r.I} for role, group in (("fit", self.runs), ("holdout", self.holdout)) for r in group]
        fit = {**f.to_dict(), "data": "SS (homogeneous simple shear)",
               "se_note": "standard errors and covariance from the runs' errors (not scaled by chi2/dof)"}
        if self.paper_kept:   # the forms written are the paper's: no fitted parameter, the fit kept for the record
            fit = {"parameters": [], "values": [], "se": [], "covariance": [], "data": fit["data"],
                   "kept": "paper's forms", "reason": self.decision(), "rejected_fit": fit}
        extra = {"description": f"calibrated from {len(self.runs)} homogeneous-shear (SS) runs"
                                f"{', ' + str(len(self.holdout)) + ' held out' if self.holdout else ''}"
                                + ("; the paper's forms kept" if self.paper_kept else ""),
                 "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                 "fit": fit, "runs": runs,
                 "software": {**versions(), **({"lammps_runs": ", ".join(lammps)} if lammps else {})}}
        if walls is not None:
            extra["walls"] = walls
        return modelfile.mapping(m.e, m.epsilon, m.g0_form, m.f0_form, m.f2_form, **extra)

    def to_dict(self) -> dict:
        return {"data": "SS", "fit": self.fit.to_dict(), "model": self.model_mapping(),
                "runs": [r.name for r in self.runs], "holdout": [r.name for r in self.holdout],
                "excluded": self.excluded, "distance_before": self.before, "distance_after": self.after,
                "distance_result": self.result, "prediction_error": self.errors, "paper_kept": self.paper_kept,
                "decision": self.decision(), "heldout_mode": self.heldout_mode, "selection": self.rounds,
                "extras": self.extras, "verdicts": self.verdicts(), "bb_runs": self.bb_rows,
                "f2_ratio": [{"run": r.name, "nu": float(a), "ratio": float(b), "se": float(c)}
                             for r, a, b, c in zip(self.all_runs, self.points.nu, self.points.f2_ratio,
                                                   self.points.f2_ratio_se)]}

    def report(self) -> str:
        return markdown(self)

    def write(self, out, walls: dict | None = None) -> list:
        """model.toml (with ``walls``, a ``[walls]`` table, where given), the figure, the report, the JSON."""


        out = make_folder(out)
        text = modelfile.dumps(self.model_mapping(walls), header="shearband model file, written by shearband calibrate; "
                               "read it with --model")
        modelfile.from_mapping(tomllib.loads(text), str(out / "model.toml"))   # what is written reads back
        files = [atomic_write(out / "model.toml", text)]
        files.append(figure(self, out / "calibration.png"))
        files.append(atomic_write(out / "calibration.md", self.report()))
        files.append(atomic_write(out / "calibration.json", to_json(self.to_dict()) + "\n"))
        return [str(f) for f in files]


def _ranges(I, ok):
    """Contiguous ranges of I (sorted) over which ok holds: [(I_lo, I_hi), ...]."""
    order = np.argsort(I)
    out, start, prev = [], None, None
    for k in order:
        if ok[k]:
            start = I[k] if start is None else start
            prev = I[k]
        elif start is not None:
            out.append((float(start), float(prev)))
            start = None
    if start is not None:
        out.append((float(start), float(prev)))
    return out


def _safe_predict(model, runs):
    try:
        return hom.predict(model, runs)
    except Exception:  # noqa: BLE001 - one run outside the model's range must not hide the rest
        keys = ("nu", "stress_ratio", "temperature")
        rows = {k: [] for k in keys}
        for r in runs:
            try:
                p = hom.predict(model, [r])
                for k in keys:
                    rows[k].append(float(p[k][0]))
            except Exception:  # noqa: BLE001
                for k in keys:
                    rows[k].append(math.nan)
        return {k: np.array(v) for k, v in rows.items()}


def calibrate_homogeneous(run_dirs, holdout=(), free=None, extras=True) -> SSCalibration:
    """Fit the forms to the SS runs in ``run_dirs`` that are not in ``holdout`` (the parameters
    by the selection rule, or MINIMAL + ``free`` when given, ``()`` for the minimal set alone);
    predict all; keep the paper's forms where the fit predicts worse."""

    hold_paths = {str(Path(p).resolve()) for p in holdout}
    every = list(dict.fromkeys([str(Path(p)) for p in run_dirs] + [str(Path(p)) for p in holdout]))
    runs_all = [hom.read_ss_run(p) for p in every]
    if not runs_all:
        raise ParameterError("runs", None, "give at least one SS run folder")
    e, eps = runs_all[0].e, runs_all[0].epsilon
    for r in runs_all[1:]:
        if not (math.isclose(r.e, e, rel_tol=1e-9) and math.isclose(r.epsilon, eps, rel_tol=1e-9)):
            raise ParameterError("runs", r.name, f"has e = {r.e:g}, epsilon = {r.epsilon:g}, the first run "
                                 f"e = {e:g}, epsilon = {eps:g}: calibrate one material at a time")
    free = None if free is None else tuple(free)
    hom.parameter_names(free or ())                 # refuse a bad --free before any work
    excluded = [{"run": r.name, "regime": r.regime} for r in runs_all if not r.regime_ok]
    usable = [r for r in runs_all if r.regime_ok]
    fit_runs = [r for r in usable if str(Path(r.path).resolve()) not in hold_paths]
    hold_runs = [r for r in usable if str(Path(r.path).resolve()) in hold_paths]
    if not fit_runs:
        raise ParameterError("runs", None, "no run left to fit (all held out or outside the theory's regime)")
    f, held_err, rounds = select(fit_runs, hold_runs, e, eps, free)
    paper = Model(e, eps, fit_runs[0].nu_s)
    both = fit_runs + hold_runs
    before = hom.distances(_safe_predict(paper, both), both)
    after = hom.distances(_safe_predict(f.model, both), both)
    n = len(fit_runs)
    errors = {"paper": {"fitted": prediction_error(before[:n]),
                        "heldout": prediction_error(before[n:] if hold_runs else before[:n])},
              "fit": {"fitted": prediction_error(after[:n]),
                      "heldout": prediction_error(after[n:]) if hold_runs else _loo_error(f.names, f, fit_runs, e, eps)},
              "cross_validation": held_err}
    worse = [k for k in ("fitted", "heldout") if not errors["fit"][k]["combined"] <= errors["paper"][k]["combined"]]
    try:
        after_se = hom.prediction_se(f, e, eps, both)
    except Exception:  # noqa: BLE001 - errors of the prediction are a courtesy
        after_se = {"nu": np.full(len(both), np.nan), "stress_ratio": np.full(len(both), np.nan)}
    rounds = [[{k: v for k, v in t.items() if k not in ("fit", "error")} for t in r] for r in rounds]
    ext = rounds[-1] if extras else []
    pts_all = hom.SSPoints.from_runs(both, e, eps)
    written = paper if worse else f.model
    dev = hom.deviations(pts_all, written)
    fit_dev = hom.deviations(pts_all, f.model) if worse else None
    return SSCalibration(fit_runs, hold_runs, excluded, pts_all, f, paper, before, after, after_se, ext, dev,
                         free, rounds=rounds,
                         errors=errors, paper_kept=worse, heldout_mode="holdout" if hold_runs else "leave-one-out",
                         fit_deviations=fit_dev)
