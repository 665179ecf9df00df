"""Standard errors of a calibrated theory's results, propagated from the fitted parameters.

A model file (:mod:`theory.modelfile`) carries each fitted parameter's standard error and their
correlations (``[fit]`` for the bulk forms, ``[walls.fit]`` for the wall law).  To first order a
result r of the theory (s/p, delta/d) has the variance ``g^T C g`` with ``g = dr/dp`` at the fitted
parameters and C their covariance.  The gradient is taken by central differences of whole solves,
a step of STEP standard errors to each side (the results are smooth in the parameters; a step of
a fraction of an error keeps the difference in the linear range the propagation assumes).  The
bulk's and the wall law's parameters come from separate fits and are taken as uncorrelated.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from theory.kit.errors import ParameterError
from theory.solver import solve as solve_theory

#: the step of the central differences, in standard errors of each parameter
STEP = 0.25
#: the results propagated
RESULTS = ("stress_ratio", "thickness")


#: Freeing one more parameter of a fit is "demanded by the data" when chi2 falls by more than
#: this (the 99.7 % point of chi2 with one degree of freedom): the rule of the bulk and the wall fits.
CHI2_DROP = 9.0


def parameters(spec) -> tuple[list, np.ndarray]:
    """The fitted parameters of a model file (names as ``g0.nu_s``, ``walls.slip_coeff``) and their
    covariance; empty where the file has no fit."""
    import scipy.linalg
    names, blocks = [], []
    fit = spec.fit or {}
    if fit.get("parameters") and fit.get("se"):
        se = np.asarray(fit["se"], dtype=float)
        if fit.get("covariance"):
            blocks.append(np.asarray(fit["covariance"], dtype=float))
        else:
            blocks.append(np.asarray(fit.get("correlation", np.eye(len(se))), dtype=float) * np.outer(se, se))
        names += list(fit["parameters"])
    law_fit = spec.walls_fit or {}
    if spec.walls is not None and law_fit.get("free") and law_fit.get("covariance"):
        names += [f"walls.{n}" for n in law_fit["free"]]
        blocks.append(np.asarray(law_fit["covariance"], dtype=float))
    return names, (scipy.linalg.block_diag(*blocks) if blocks else np.zeros((0, 0)))


def with_parameter(spec, name: str, value: float):
    """A copy of the model spec with one fitted parameter changed."""
    head, _, attr = name.partition(".")
    if head == "g0":
        return dataclasses.replace(spec, g0=dataclasses.replace(spec.g0, **{attr: value}))
    if head == "f0":
        return dataclasses.replace(spec, f0=dataclasses.replace(spec.f0, **{attr: value}))
    if head == "walls":
        return dataclasses.replace(spec, walls=dataclasses.replace(spec.walls, **{attr: value}))
    if head in ("f2", "f2_scale"):   # f2.scale, f2.exponent, ...; f2_scale is f2.scale
        attr = attr or "scale"
        if dataclasses.is_dataclass(getattr(spec, "f2", None)):
            return dataclasses.replace(spec, f2=dataclasses.replace(spec.f2, **{attr: value}))
        if attr == "scale":
            return dataclasses.replace(spec, f2_scale=value)
    raise ParameterError("parameter", name, "is not a parameter of the model file's forms or wall law")


def solution_se(spec, scene, solve=None) -> dict:
    """Standard errors of s/p and delta/d of ``scene`` solved with ``spec`` (a ModelSpec), from
    the covariance of its fitted parameters; {} where the model has no fit or a solve fails."""

    solve = solve or (lambda sp: solve_theory(scene.case, scene.U, **sp.solve_kwargs(scene)))
    names, cov = parameters(spec)
    if scene.case in ("BB", "BE") and spec.wall_law_for(scene) is None:   # the law does not hold here
        keep = [i for i, n in enumerate(names) if not n.startswith("walls.")]
        names, cov = [names[i] for i in keep], cov[np.ix_(keep, keep)]
    if not names:
        return {}
    grads = np.zeros((len(RESULTS), len(names)))
    for k, n in enumerate(names):
        base = _value(spec, n)
        h = STEP * math.sqrt(cov[k, k]) if cov[k, k] > 0 else 0.0
        if h == 0.0:
            continue
        try:
            plus, minus = solve(with_parameter(spec, n, base + h)), solve(with_parameter(spec, n, base - h))
        except ParameterError:
            return {}
        if not (plus.converged and minus.converged):
            return {}
        for i, r in enumerate(RESULTS):
            grads[i, k] = (getattr(plus, r) - getattr(minus, r)) / (2 * h)
    var = np.einsum("ik,kl,il->i", grads, cov, grads)
    return {r: float(math.sqrt(max(v, 0.0))) for r, v in zip(RESULTS, var)} | {"parameters": names}


def _value(spec, name: str) -> float:
    head, _, attr = name.partition(".")
    if head in ("g0", "f0", "walls"):
        return float(getattr(getattr(spec, head), attr))
    if dataclasses.is_dataclass(getattr(spec, "f2", None)):
        return float(getattr(spec.f2, attr or "scale"))
    return float(spec.f2_scale)
