"""A wall law fitted from the walls blocks of BB runs (``shearband calibrate ... --walls BB_RUN...``).

Each BB run gives two points, one at each wall (:func:`comparison.bb.walls.measure`): the first
layer's temperature T (the bins within one diameter of the theory's boundary plane), the
contact-weighted slip, the dissipation rate in the collisions of the flow with that wall per unit
area D, and the wall's shear stress s, each with its standard error.  The law of
:class:`theory.walllaw.PowerLawWall` is fitted to them::

    u_slip = a_u T^b_u,     D_wall = a_D T^b_D      (Q = s u_slip - D_wall follows)

by weighted least squares in the measured values (not their logarithms: a slip can be near
zero), with the error of T carried into each point's variance (effective variance:
``se_y^2 + (dy/dT)^2 se_T^2``).  The minimal fit frees the two coefficients at the default
exponents (b_u = 1, b_D = 1/2); an exponent is freed where chi2 falls by more than CHI2_DROP,
the rule of the bulk calibration.  Slip and dissipation are fitted separately (their points are
treated as independent); standard errors come from the Jacobian, not scaled by chi2/dof, and
chi2/dof is reported beside them.

All runs must share one wall build (:func:`theory.walllaw.wall_build`); runs of different builds
given together are refused in one line.  In the theory the law is evaluated at the state at the
wall itself (T = p/(rho f1(nu)) there), while the DEM's T is the first layer's mean: the report of
a prediction gives the theory's first-layer T beside the DEM's, which says how far apart the two are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from comparison.bb.compare import compare_run
from dem.runfolder import RunFolder
from theory.kit.errors import ParameterError
from theory.kit.files import atomic_write
from theory.kit.numfmt import format_pm
from theory.uncertainty import CHI2_DROP
from theory.walllaw import PowerLawWall, describe_build, same_build, wall_build

#: the two laws fitted, each (quantity, coefficient name, exponent name, default exponent)
LAWS = (("slip", "slip_coeff", "slip_exponent", 1.0),
        ("dissipation", "dissipation_coeff", "dissipation_exponent", 0.5))


@dataclass(frozen=True)
class WallPoint:
    """One wall of one BB run: the first layer's T and the wall's slip, dissipation, shear stress."""

    run: str
    wall: str
    T: float
    T_se: float
    slip: float
    slip_se: float
    dissipation: float
    dissipation_se: float
    shear_stress: float
    nu: float
    H: float
    U: float


@dataclass
class WallFit:
    """The fitted law with its standard errors, covariance, chi2 and points."""

    law: PowerLawWall
    names: list
    values: list
    se: list
    covariance: list
    chi2: dict
    dof: dict
    freed: list
    points: list = field(default_factory=list)

    def to_mapping(self) -> dict:
        """The ``[walls]`` table of model.toml (law, build, fit)."""
        build = {k: v for k, v in self.law.build.items() if v is not None}
        return self.law.to_mapping() | {"build": build, "fit": {
            "free": list(self.names), "se": [float(x) for x in self.se],
            "covariance": [[float(x) for x in row] for row in self.covariance],
            "chi2": {k: float(v) for k, v in self.chi2.items()}, "dof": {k: int(v) for k, v in self.dof.items()},
            "exponents_freed": list(self.freed),
            "runs": sorted({p.run for p in self.points}),
            "method": "weighted least squares of slip and dissipation at each wall against the first layer's T "
                      "(effective variance); an exponent freed where chi2 falls by more than "
                      f"{CHI2_DROP:g}"}}

    def lines(self) -> list[str]:
        """The fit in words, one line per law, and the points."""
        out = [f"Wall law for {describe_build(self.law.build)}, from {len({p.run for p in self.points})} BB runs "
               f"({len(self.points)} walls):"]
        for q, cn, en, _ in LAWS:
            k = self.names.index(cn)
            txt = f"- {q}: {cn} = {format_pm(self.values[k], self.se[k])}"
            if en in self.names:
                j = self.names.index(en)
                txt += f", {en} = {format_pm(self.values[j], self.se[j])} (freed: chi2 fell by more than {CHI2_DROP:g})"
            else:
                txt += f", {en} = {getattr(self.law, en):g} (fixed)"
            out.append(txt + f"; chi2/dof = {self.chi2[q]:.3g}/{self.dof[q]}")
        out.append("")
        out.append("| run | wall | H | U | T (first layer) | slip | slip (law) | D | D (law) |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for p in self.points:
            u, D, _ = self.law.values(p.T, p.shear_stress)
            out.append(f"| {p.run} | {p.wall} | {p.H:g} | {p.U:g} | {format_pm(p.T, p.T_se)} | "
                       f"{format_pm(p.slip, p.slip_se)} | {u:.4g} | {format_pm(p.dissipation, p.dissipation_se)} | "
                       f"{D:.4g} |")
        return out


def wall_points(run_dirs, progress=None) -> tuple[list, dict]:
    """The points of each run's walls block and the build they share (refused if they differ)."""


    points, build, first = [], None, None
    folders = [r if isinstance(r, RunFolder) else RunFolder.open(r) for r in run_dirs]   # readable before any work
    for rf in folders:
        if rf.scene.case != "BB":
            raise ParameterError("--walls", str(rf.path), f"must be BB runs (this one is case {rf.scene.case})")
        b = wall_build(rf.scene)
        if build is None:
            build, first = b, rf.path.name
        elif not same_build(build, b):
            raise ParameterError("--walls", str(rf.path), f"has {describe_build(b)}, {first} has "
                                 f"{describe_build(build)}: give BB runs of one wall build together")
    for rf in folders:
        if progress:
            progress(f"walls of {rf.path.name}")
        points += points_of(rf, compare_run(rf))
    return points, build


def points_of(rf, comparison) -> list:
    """The two points (bottom and top wall) of a BB run from its comparison's walls block."""
    if "unavailable" in comparison.walls:
        raise ParameterError("--walls", str(rf.path), f"has no walls block: {comparison.walls['unavailable']}")
    points = []
    for w in ("bottom", "top"):
        b = comparison.walls[w]
        layer = b["first_layer"]
        vals = (layer["T"]["mean"], layer["T"]["se"], b["slip"]["mean"], b["slip"]["se"],
                b["dissipation"]["mean"], b["dissipation"]["se"])
        if not all(v is not None and math.isfinite(v) for v in vals) or vals[0] <= 0:
            raise ParameterError("--walls", str(rf.path), f"its {w} wall has no finite T, slip or dissipation "
                                 "with errors (too short a production?)")
        points.append(WallPoint(rf.path.name, w, *vals, b["shear_stress"]["mean"], layer["nu"]["mean"],
                                float(rf.scene.H), float(rf.scene.U)))
    return points


def _fit_one(T, Tse, y, yse, b_default, free_exponent):
    """Coefficient (and exponent) of y = a T^b: (values, covariance, chi2)."""
    import scipy.optimize

    def model(p):
        a, b = (p[0], p[1]) if free_exponent else (p[0], b_default)
        return a, b, a * T ** b

    def res(p):
        a, b, f = model(p)
        sig = np.sqrt(yse ** 2 + (a * b * T ** (b - 1.0) * Tse) ** 2)
        return (y - f) / sig

    a0 = max(float(np.sum(y * T ** b_default) / np.sum(T ** (2 * b_default))), 1e-12)
    p0 = [a0, b_default] if free_exponent else [a0]
    bounds = ([0.0, -5.0], [np.inf, 5.0]) if free_exponent else ([0.0], [np.inf])
    sol = scipy.optimize.least_squares(res, p0, bounds=bounds, x_scale="jac")
    J = sol.jac
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((len(p0), len(p0)), np.nan)
    return sol.x, cov, float(np.sum(sol.fun ** 2))


def fit_wall_law(points, build, free=()) -> WallFit:
    """Fit the law to the points (module docstring); ``free`` forces exponents free by name."""
    import scipy.linalg
    if len(points) < 3:
        raise ParameterError("--walls", len(points), "needs at least two BB runs (two walls each)")
    T = np.array([p.T for p in points])
    Tse = np.array([p.T_se for p in points])
    names, values, blocks, chi2, dof, freed = [], [], [], {}, {}, []
    kw = {}
    for q, cn, en, b0 in LAWS:
        y = np.array([getattr(p, q) for p in points])
        yse = np.array([getattr(p, q + "_se") for p in points])
        x1, c1, chi1 = _fit_one(T, Tse, y, yse, b0, False)
        x2, c2, chi2_free = _fit_one(T, Tse, y, yse, b0, True)
        use_free = en in free or chi1 - chi2_free > CHI2_DROP
        x, c, ch = (x2, c2, chi2_free) if use_free else (x1, c1, chi1)
        names += [cn, en] if use_free else [cn]
        values += list(map(float, x))
        blocks.append(c)
        chi2[q], dof[q] = ch, len(points) - len(x)
        kw[cn] = float(x[0])
        kw[en] = float(x[1]) if use_free else b0
        if use_free:
            freed.append(en)
    cov = scipy.linalg.block_diag(*blocks)   # slip and dissipation fitted apart: uncorrelated
    law = PowerLawWall(**kw, build=dict(build))
    return WallFit(law, names, values, [float(math.sqrt(max(v, 0.0))) for v in np.diag(cov)],
                   cov.tolist(), chi2, dof, freed, list(points))


def calibrate_walls(run_dirs, free=(), progress=None) -> WallFit:
    """The wall law of BB runs of one build (points measured, then fitted)."""
    points, build = wall_points(run_dirs, progress)
    return fit_wall_law(points, build, free)


def write_report(out, fit: WallFit) -> list:
    """``out/walls.md``: the fit and its points (the law itself goes into model.toml's ``[walls]``,
    :meth:`WallFit.to_mapping`)."""
    from pathlib import Path


    return [str(atomic_write(Path(out) / "walls.md", "\n".join(fit.lines()) + "\n"))]
