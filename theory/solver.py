"""The theory solver's facade: steady plane shear at fixed pressure between erodible and/or bumpy boundaries.

The unknowns are the profiles of volume fraction ``nu`` and fluctuation-energy flux ``Q`` on
``xi = y/delta`` in [0, 1], the shear stress ``s`` and the gap ``delta`` (all in d, rho, p).
With ``T = 1/f1(nu)`` (Eq. 2) the balances (7)-(9) become::

    d nu/d xi = delta Q A(nu)                nu' = Q/(T^(3/2) f4 (ln f1)_nu)
    d Q/d xi  = delta (s^2 B(nu) - C(nu)/s)  Q'  = s^2/(T^(1/2) f2) - Gamma
    d u/d xi  = delta s B(nu)                u'  = s/(T^(1/2) f2)

``u`` does not enter the other two, so it is eliminated: its two boundary values become one
integral condition, evaluated by Clenshaw-Curtis quadrature.  Four conditions close the
system: one flux condition at each boundary, the velocity difference, and either the bed
volume fraction (an erodible boundary) or the hold-up H (two bumpy walls).

Discretisation: rectangular Chebyshev collocation (Driscoll & Hale 2016) on N + 1 Lobatto
nodes, with the volume fraction carried as ``w = ln(nu_s - nu)`` (smooth up to jamming);
Newton's method with the exact Jacobian, affine-invariant damping (Deuflhard) and chord steps
near convergence; N raised until the Chebyshev coefficients of nu and Q have decayed to the
tolerance.  A result labelled ``converged`` has also passed an independent residual check of
the ODEs and boundary conditions on a uniform grid between the nodes.  Sweeps continue along a
parameter with a cubic Hermite predictor (tangents from the factorised Jacobian) and halve the
step where Newton fails; a sweep along U solves one point alone and the others in waves
outwards from it, each wave's points together, one Newton iteration on the stacked systems
(:func:`sweep`).

The work is split by responsibility: :mod:`theory.problem` (boundaries and problems),
:mod:`theory.collocation` (the discretisation), :mod:`theory.newton` (the iteration and the
mesh refinement), :mod:`theory.solution` (the result type) and :mod:`theory.continuation`
(continuation and sweeps); this module holds the public functions ``solve``, ``sweep``,
``continuation`` and ``solve_scene`` and re-exports the names others import.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from theory.collocation import FLUX_FLOOR, cold_guess, resample, residual, residual_check, to_nu, to_w  # noqa: F401
from theory.continuation import _continue, _solve_with_fallback, _sweep_batched, _sweep_sorted, continue_problem  # noqa: F401
from theory.f2forms import F2Scale
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene
from theory.model import F0Paper, Model
from theory.modelfile import solve_kwargs
from theory.newton import NODES_MAX, newton, solve_problem  # noqa: F401
from theory.problem import (  # noqa: F401
    Boundary,
    Problem,
    _check_tol,
    _check_U,
    _collapse_limit,
    be_collapse_limit,
    imposed,
    make_problem,
)
from theory.solution import REGIME_MESSAGES, TERMINATION_MESSAGES, THIN_BAND_THICKNESS, Solution, _solution_of  # noqa: F401


def _model_and_params(case, e, epsilon, nu_s, psi, H, g0, f0, mu=None, model=None):
    if model is not None:
        given = [k for k, v in dict(e=e, epsilon=epsilon, nu_s=nu_s, g0=g0, f0=f0, mu=mu).items() if v is not None]
        if given:
            raise ParameterError(given[0], None, "give either a model or the material parameters, not both")
        if not isinstance(model, Model):
            raise ParameterError("model", model, "must be a theory.model.Model")
        e, epsilon, nu_s = model.e, model.epsilon, model.nu_s
    scene = Scene.from_params(case, 1.0, e=e, epsilon=epsilon, nu_s=nu_s, psi=psi, H=H, mu=mu)
    if model is None:
        given_nu_s = nu_s if nu_s is not None else (None if hasattr(g0, "derivatives") else scene.nu_s)
        model = Model(scene.e, scene.epsilon, given_nu_s, g0=g0, f0=f0)
    params = scene.theory_params()
    if model.bed_fraction != 0.99:
        params["bed_fraction"] = model.bed_fraction
    if g0 is not None:
        params["g0"] = repr(model.g0_form)
        params["nu_s"] = model.nu_s
    if f0 is not None or model.f0_form != F0Paper():   # a model given whole: record what it changes
        params["f0"] = repr(model.f0_form)
    if model.f2_form != F2Scale():
        if isinstance(model.f2_form, F2Scale):
            params["f2_scale"] = model.f2_scale
        else:
            params["f2"] = repr(model.f2_form)
    return scene.case, model, params, scene.psi, scene.H






def solve(case: str, U: float, *, e: float | None = None, epsilon: float | None = None,
          nu_s: float | None = None, psi: float | None = None, H: float | None = None,
          mu: float | None = None, g0=None, f0=None, model: Model | None = None, tol: float = 1e-10,
          nodes: int | None = None, max_nodes: int = NODES_MAX, guess: Solution | None = None,
          wall_slip=None, wall_flux=None, wall_law=None) -> Solution:
    """Solve one steady problem at fixed pressure; unknowns delta and s.

    Parameters default to the paper's (e = 0.7, epsilon = 0.53, nu_s = 0.587, psi = pi/4,
    H = 10).  ``g0`` and ``f0`` replace the paper's forms (see :mod:`theory.model`).
    ``model`` (a :class:`~theory.model.Model`) replaces e, epsilon, nu_s, g0 and f0 at once.
    ``guess`` is a previous solution to start from.  Always returns a :class:`Solution`.

    The hybrid solve (BE, BB): ``wall_slip`` imposes the slip at the bumpy wall(s) in place of
    Eq. 11, ``wall_flux`` the energy flux in place of Eq. 12; each is one number (every bumpy
    wall) or a (bottom, top) pair (BB), and either may be given alone.  ``wall_slip`` is the
    speed of the flow relative to the wall at that wall (>= 0, in (p/rho)^(1/2)); ``wall_flux``
    the flux of fluctuation energy *into* the flow through that wall (positive: the wall is a
    source, as Q_B of Eq. 12; in p (p/rho)^(1/2)); so Q(0) = q_bottom and Q(delta) = -q_top.
    ``wall_law`` (a form of :mod:`theory.walllaw`, fitted by ``shearband calibrate --walls``)
    gives the slip and the flux at every bumpy wall from the solution's own state there, inside
    the Newton system.  ``Solution.boundary_conditions`` records which conditions held.
    """
    t0 = time.perf_counter()
    U = _check_U(U)
    tol = _check_tol(tol)
    case, model, params, psi, H = _model_and_params(case, e, epsilon, nu_s, psi, H, g0, f0, mu, model)
    problem = make_problem(case, U, model, psi, H, wall_slip, wall_flux, wall_law)
    _record_walls(problem, params)
    limit = _collapse_limit(problem, case)
    if limit == {} and imposed(problem):
        slips = [b.slip for b in (problem.bottom, problem.top) if b.kind == "bumpy"]
        if all(v is not None for v in slips) and sum(slips) >= U > 0:
            return _solution_of(Solution(case=case, U=U, params=params, status="no_solution",
                                         message=f"The imposed wall slip ({sum(slips):.6g} in all) is not below "
                                                 f"U = {U:g}: no shear is left for the layer.",
                                         solve_time=time.perf_counter() - t0), problem)
    sol = _solve_with_fallback(problem, case, params, tol, nodes, max_nodes, guess, limit, t0)
    return _solution_of(sol, problem)


def _record_walls(problem: Problem, params: dict) -> None:
    """The imposed wall values (as (bottom, top) pairs) and the wall law into the parameters a
    solution reports."""
    for key, attr in (("wall_slip", "slip"), ("wall_flux", "flux")):
        pair = [getattr(b, attr) for b in (problem.bottom, problem.top)]
        if any(v is not None for v in pair):
            params[key] = pair
    laws = [b.law for b in (problem.bottom, problem.top) if b.law is not None]
    if laws:
        params["wall_law"] = repr(laws[0])


def sweep(case: str, U_values: Sequence[float], *, e=None, epsilon=None, nu_s=None, psi=None, H=None,
          mu=None, g0=None, f0=None, model: Model | None = None, tol: float = 1e-10,
          max_nodes: int = NODES_MAX, batch: bool = True, wall_slip=None, wall_flux=None,
          wall_law=None) -> list[Solution]:
    """Solutions at each U, returned in the order given.

    Continuation starts at the value nearest U = 1 (where a cold start is reliable) and goes
    outwards in both directions, with a tangent predictor and step halving where Newton fails.
    With ``batch`` (the default) and at least BATCH_MIN_POINTS values, only the value nearest
    U = 1 is solved alone; the others go in WAVES waves outwards from it, each wave's points
    started from the Hermite extrapolant of the last two solved points on their side and
    solved together by one stacked Newton iteration, each point accepted by the same tests as
    a single solve (any that fails one is solved again by continuation from a solved
    neighbour).  ``wall_slip`` and ``wall_flux``
    impose wall values, and ``wall_law`` a wall law, as in :func:`solve`.
    """
    U_values = [_check_U(U) for U in U_values]
    tol = _check_tol(tol)
    case, model, params, psi, H = _model_and_params(case, e, epsilon, nu_s, psi, H, g0, f0, mu, model)
    if not U_values:
        return []
    problem = make_problem(case, U_values[0], model, psi, H, wall_slip, wall_flux, wall_law)
    _record_walls(problem, params)
    order = np.argsort(U_values, kind="stable")
    Us = np.asarray(U_values)[order]
    out = _sweep_batched(problem, case, params, Us, tol, max_nodes) if batch else None
    if out is None:
        out = _sweep_sorted(problem, case, params, Us, tol, max_nodes)
    result = [None] * len(Us)
    for rank, idx in enumerate(order):
        result[idx] = _solution_of(out[rank], problem)
    return result


def continuation(case: str, name: str, values: Sequence[float], *, U: float, tol: float = 1e-10,
                 g0=None, f0=None, model: Model | None = None, wall_law=None, **params) -> list[Solution]:
    """Solutions along any one of H, psi, e, epsilon or nu_s (or U) with the others fixed,
    visited in the order given (``model`` fixes the material: then only U, H or psi;
    ``wall_law`` holds at every bumpy wall, as in :func:`solve`)."""
    allowed = ("U", "H", "psi", "e", "epsilon", "nu_s")
    if name not in allowed:
        raise ParameterError("name", name, f"must be one of {', '.join(allowed)}")
    if name == "U":
        return sweep(case, values, tol=tol, g0=g0, f0=f0, model=model, wall_law=wall_law, **params)
    if model is not None and name not in ("H", "psi"):
        raise ParameterError("name", name, "with a model only U, H or psi can vary (the model fixes the material)")
    tol = _check_tol(tol)
    values = [float(v) for v in values]
    for v in values:  # validate every value before any work
        _model_and_params(case, **{k: params.get(k) for k in ("e", "epsilon", "nu_s", "psi", "H")} | {name: v},
                          g0=g0, f0=f0, model=model)
    case, model, base, psi, H = _model_and_params(
        case, **{k: params.get(k) for k in ("e", "epsilon", "nu_s", "psi", "H")} | {name: values[0]}, g0=g0, f0=f0,
        model=model)
    problem = make_problem(case, _check_U(U), model, psi, H, wall_law=wall_law)
    _record_walls(problem, base)
    return [_solution_of(sol, problem) for sol in _continue(problem, case, base, values, tol, NODES_MAX, attr=name)]


def solve_scene(scene: Scene, spec=None, **kw) -> Solution:
    """Solve the theory for a scene: its case and U, with its own material and the paper's wall
    conditions, or with a model file's forms and wall law (``spec``, a
    :class:`theory.modelfile.ModelSpec`: :meth:`~theory.modelfile.ModelSpec.solve_kwargs`, which
    also refuses a scene of another material); ``kw``: further keywords of :func:`solve` (tol,
    wall_slip, wall_flux, wall_law).  Every caller that solves a scene solves it here."""
    return solve(scene.case, scene.U, **solve_kwargs(spec, scene), **kw)
