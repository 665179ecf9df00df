"""``shearband calibrate`` on homogeneous (SS) runs: the fit, the verdicts, model.toml and the report.

:func:`calibrate_homogeneous` reads the runs, fits (:mod:`comparison.homogeneous`), predicts
every run (fitted and held out) with the paper's forms and with the fitted ones, and measures
against issue 9's bar: s/p and nu within 3 % (or 2 DEM standard errors) at every I used, held-out
I within 3 %.  :meth:`SSCalibration.write` writes ``model.toml`` (read back by ``--model``),
``calibration.md``, ``calibration.png`` and ``calibration.json``.
"""

from __future__ import annotations

import datetime
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from theory.errors import ParameterError

from . import homogeneous as hom

from .homogeneous import BAR_RELATIVE, BAR_Z, CHI2_DROP, HOLDOUT_RELATIVE  # noqa: F401 - the verdicts' bars

CANDIDATES = ("f0.exponent", "f0.nu_c", "f0.nu_0", "f2_scale")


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
    deviations: dict
    free: tuple = ()
    bb_rows: list = field(default_factory=list)

    # ------------------------------------------------------------------ verdicts
    @property
    def all_runs(self):
        return self.runs + self.holdout

    def verdicts(self) -> dict:
        n = len(self.runs)
        fitted_ok = [hom.within_bar(r, BAR_RELATIVE, BAR_Z) for r in self.after[:n]]
        hold_ok = [all(abs(r[q]["relative"]) <= HOLDOUT_RELATIVE for q in ("stress_ratio", "nu"))
                   for r in self.after[n:]]
        causes = []
        for i, r in enumerate(self.after):
            ok = fitted_ok[i] if i < n else hold_ok[i - n]
            if not ok:
                z = {k: float(self.deviations[k]["z"][i]) for k in ("g0", "f0", "f2")}
                sh = self.deviations["shares"]
                share = {q: {k: float(sh[q][k][i]) for k in z} for q in ("stress_ratio", "nu")}
                # the quantity that misses most (against the 3 % bar), and the function with the largest share in it
                worst_q = max(("stress_ratio", "nu"), key=lambda q: abs(r[q]["relative"]))
                cause = max(z, key=lambda k: abs(share[worst_q][k]))
                causes.append({"run": r["run"], "I": r["I"], "cause": cause, "quantity": worst_q,
                               "miss": float(r[worst_q]["relative"]), "z": z, "shares": share})
        held = _ranges([r["I"] for r in self.after[:n]], fitted_ok)
        return {"fitted_within_bar": fitted_ok, "holdout_within_3pct": hold_ok,
                "met": bool(all(fitted_ok) and all(hold_ok) and n > 0),
                "I_ranges_within_bar": held, "misses": causes}

    # ------------------------------------------------------------------ outputs
    def model_mapping(self) -> dict:
        from theory import modelfile
        from theory.provenance import versions

        m = self.fit.model
        f = self.fit
        lammps = sorted({r.versions.get("lammps", "") for r in self.all_runs} - {""})
        runs = [{"name": r.name, "path": r.path, "case": "SS", "scene_hash": r.scene_hash, "role": role,
                 "I": r.I} for role, group in (("fit", self.runs), ("holdout", self.holdout)) for r in group]
        extra = {"description": f"calibrated from {len(self.runs)} homogeneous-shear (SS) runs"
                                f"{', ' + str(len(self.holdout)) + ' held out' if self.holdout else ''}",
                 "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                 "fit": {**f.to_dict(), "data": "SS (homogeneous simple shear)",
                         "se_note": "standard errors from the runs' errors (not scaled by chi2/dof)"},
                 "runs": runs, "software": {**versions(), **({"lammps_runs": ", ".join(lammps)} if lammps else {})}}
        if "f2_scale" in f.names:
            extra["f2_scale_se"] = float(f.se[f.names.index("f2_scale")])
        return modelfile.mapping(m.e, m.epsilon, m.g0_form, m.f0_form, m.f2_scale, **extra)

    def to_dict(self) -> dict:
        return {"data": "SS", "fit": self.fit.to_dict(), "model": self.model_mapping(),
                "runs": [r.name for r in self.runs], "holdout": [r.name for r in self.holdout],
                "excluded": self.excluded, "distance_before": self.before, "distance_after": self.after,
                "extras": self.extras, "verdicts": self.verdicts(), "bb_runs": self.bb_rows,
                "f2_ratio": [{"run": r.name, "nu": float(a), "ratio": float(b), "se": float(c)}
                             for r, a, b, c in zip(self.all_runs, self.points.nu, self.points.f2_ratio,
                                                   self.points.f2_ratio_se)]}

    def report(self) -> str:
        from .calibrate_ss_report import markdown

        return markdown(self)

    def write(self, out) -> list:
        from theory import modelfile
        from theory.fileio import atomic_write, make_folder

        from .calibrate_ss_report import figure
        from .compare import to_json

        out = make_folder(out)
        text = modelfile.dumps(self.model_mapping(), header="shearband model file, written by shearband calibrate; "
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


def calibrate_homogeneous(run_dirs, holdout=(), free=(), extras=True) -> SSCalibration:
    """Fit the forms to the SS runs in ``run_dirs`` that are not in ``holdout``; predict all."""
    from theory.model import Model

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
    excluded = [{"run": r.name, "regime": r.regime} for r in runs_all if not r.regime_ok]
    usable = [r for r in runs_all if r.regime_ok]
    fit_runs = [r for r in usable if str(Path(r.path).resolve()) not in hold_paths]
    hold_runs = [r for r in usable if str(Path(r.path).resolve()) in hold_paths]
    if not fit_runs:
        raise ParameterError("runs", None, "no run left to fit (all held out or outside the theory's regime)")
    pts_fit = hom.SSPoints.from_runs(fit_runs, e, eps)
    f = hom.fit(pts_fit, e, eps, free=tuple(free))
    nu_s_table = fit_runs[0].nu_s
    paper = Model(e, eps, nu_s_table)
    both = fit_runs + hold_runs
    before = hom.distances(_safe_predict(paper, both), both)
    after = hom.distances(_safe_predict(f.model, both), both)
    try:
        after_se = hom.prediction_se(f, e, eps, both)
    except Exception:  # noqa: BLE001 - errors of the prediction are a courtesy
        after_se = {"nu": np.full(len(both), np.nan), "stress_ratio": np.full(len(both), np.nan)}
    ext = []
    if extras:
        for c in CANDIDATES:
            if c in f.names:
                continue
            try:
                g = hom.fit(pts_fit, e, eps, free=tuple(f.names[2:]) + (c,), start=f.model)
            except ParameterError as exc:
                ext.append({"parameter": c, "chi2": math.nan, "drop": math.nan, "note": str(exc)})
                continue
            i = g.names.index(c)
            # freeing f2_scale adds the f2-ratio residuals: compare with them held at the fit's scale
            ref = hom.fit(pts_fit, e, eps, free=tuple(f.names[2:]), start=f.model, f2_residuals=True).chi2 \
                if c == "f2_scale" else f.chi2
            ext.append({"parameter": c, "value": float(g.values[i]), "se": float(g.se[i]), "chi2": g.chi2,
                        "chi2_before": ref, "drop": ref - g.chi2, "demanded": bool(ref - g.chi2 > CHI2_DROP),
                        "status": g.status})
    pts_all = hom.SSPoints.from_runs(both, e, eps)
    dev = hom.deviations(pts_all, f.model)
    return SSCalibration(fit_runs, hold_runs, excluded, pts_all, f, paper, before, after, after_se, ext, dev,
                         tuple(free))
