"""Continuation along a parameter (U, H, psi, or one of the model's): a cubic Hermite predictor
with tangents from the factorised Jacobian and step halving where Newton fails; the fallback
of a single solve (continuation from a velocity where a cold start is reliable); and the
sweeps along U, point by point or batched (anchors by continuation, the points between them
solved together by one stacked Newton iteration)."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from theory.collocation import _check_batch, _resolution_batch, _unpack, resample, residual
from theory.newton import NODES_INITIAL, RESIDUAL_FACTOR, RESIDUAL_FLOOR, _lu_solve, _newton_batch, _solve_problem
from theory.problem import Problem, _collapse_limit
from theory.solution import Solution, _build_solution, _no_band, _no_shear

CONTINUATION_HALVINGS = 5  # a failed continuation step is split at most 2^5 times
ANCHOR_VELOCITIES = (1.0, 0.5, 2.0, 0.3, 3.0, 5.0, 10.0)
FALLBACK_RATIO = 1.2  # continuation from an anchor changes U by at most this factor per step
BATCH_MIN_POINTS = 6    # sweeps of fewer (solvable) points go point by point
ANCHOR_RATIO = 4.0      # anchors of a batched sweep are at most this factor apart in U


def _solve_with_fallback(problem, case, params, tol, nodes, max_nodes, guess, limit, t0):
    U = problem.U
    if U == 0:
        return _no_shear(case, U, params, t0)
    if limit and U <= limit["U_min"]:
        return _no_band(case, U, params, limit, t0)
    if guess is not None and guess._z is not None:
        N0, z0 = guess._N, guess._z
        if nodes is not None and nodes != N0:
            z0, N0 = resample(z0, N0, nodes), nodes
    else:
        N0, z0 = (nodes or NODES_INITIAL), None
    sol = _solve_problem(problem, case, params, z0, N0, tol, max_nodes)
    if not sol.converged and guess is None:
        # continuation from a velocity at which a cold start is reliable
        anchor = _anchor(problem, tol, max_nodes, limit)
        if anchor is not None and not math.isclose(anchor.U, U):
            steps = max(4, int(math.ceil(abs(math.log(U / anchor.U)) / math.log(FALLBACK_RATIO))))
            path = np.geomspace(anchor.U, U, steps + 1)[1:]
            sols = _continue(problem, case, params, path, tol, max_nodes, start=anchor)
            if sols[-1].converged:
                sol = sols[-1]
    sol.limit = limit
    sol.solve_time = time.perf_counter() - t0
    return sol


def _anchor(problem: Problem, tol, max_nodes, limit) -> Solution | None:
    """A converged cold start at one of a few velocities, or None."""
    for U in ANCHOR_VELOCITIES:
        if U == problem.U or (limit and U <= limit["U_min"]):
            continue
        sol = _solve_problem(dataclasses.replace(problem, U=U), "", {}, None, NODES_INITIAL, tol, max_nodes)
        if sol.converged:
            return sol
    return None


def _with(problem: Problem, attr: str, value: float) -> Problem:
    if attr in ("U", "H"):
        return dataclasses.replace(problem, **{attr: float(value)})
    if attr == "psi":
        def b(bd):
            return dataclasses.replace(bd, psi=float(value)) if bd.kind == "bumpy" else bd
        return dataclasses.replace(problem, bottom=b(problem.bottom), top=b(problem.top))
    return dataclasses.replace(problem, model=problem.model.replace(**{attr: float(value)}))


def _tangent(problem: Problem, attr: str, value: float, sol: Solution) -> np.ndarray | None:
    """dz/d(attr) at a converged solution: -J^(-1) dR/d(attr) (exact for U, else differenced)."""
    if sol._lu is None:
        return None
    N = sol._N
    if attr == "U":
        dR = np.zeros_like(sol._z)
        dR[2 * N + 2] = -1.0
    else:
        h = 1e-7 * max(abs(value), 1e-3)
        R0, _ = residual(_with(problem, attr, value), sol._z, N, jacobian=False)
        R1, _ = residual(_with(problem, attr, value + h), sol._z, N, jacobian=False)
        dR = (R1 - R0) / h
    t = -_lu_solve(sol._lu, dR)
    return t if np.isfinite(t).all() else None


def _hermite(v0, z0, t0, v1, z1, t1, v):
    """The cubic through (v0, z0) and (v1, z1) with slopes t0 and t1 there, at v (v0 != v1)."""
    D = v1 - v0
    tau = (v - v0) / D
    tau2 = tau * tau
    tau3 = tau2 * tau
    return ((2 * tau3 - 3 * tau2 + 1) * z0 + ((tau3 - 2 * tau2 + tau) * D) * t0
            + (3 * tau2 - 2 * tau3) * z1 + ((tau3 - tau2) * D) * t1)


def _predict(prev, target, nu_s, log=False):
    """Extrapolation from the last converged points and their tangents: the cubic Hermite
    polynomial through the last two (value, tangent) pairs, or the tangent line from one; in
    ln(value) when ``log`` (U and H, along which the solutions vary like powers)."""
    v1, z1, N1, t1 = prev[-1]
    if t1 is None:
        return z1, N1
    log = log and v1 > 0 and target > 0
    if len(prev) == 2 and prev[-2][3] is not None and prev[-2][2] == N1 and prev[-2][0] != v1 \
            and (not log or prev[-2][0] > 0):
        v0, z0, _, t0 = prev[-2]
        if log:
            v0, v1, target, t0, t1 = math.log(v0), math.log(v1), math.log(target), v0 * t0, v1 * t1
        z = _hermite(v0, z0, t0, v1, z1, t1, target)
    elif log:
        z = z1 + (math.log(target / v1) * v1) * t1
    else:
        z = z1 + (target - v1) * t1
    w, _, s, delta = _unpack(z, N1)
    if not (s > 0 and delta > 0 and (w < math.log(nu_s)).all()):
        return z1, N1
    return z, N1


def _continue(problem: Problem, case, params, values, tol, max_nodes, attr="U", start=None) -> list[Solution]:
    """Continuation along ``attr`` of the problem (U, H, psi) or of the model (e, epsilon,
    nu_s) through ``values``, from ``start`` (a converged Solution) or a cold start."""
    sols: list[Solution] = []
    prev: list = []
    if start is not None and start.converged:
        v = start.U if attr == "U" else float(start.params.get(attr, math.nan))
        prev = [(v, start._z, start._N, _tangent(_with(problem, attr, v), attr, v, start))]
    limit = _collapse_limit(problem, case) if attr == "U" else {}
    for target in values:
        t0 = time.perf_counter()
        par = {**params, attr: float(target)} if attr != "U" else params
        p = _with(problem, attr, target)
        if attr == "U" and (target == 0 or (limit and target <= limit["U_min"])):
            sol = _no_shear(case, 0.0, par, t0) if target == 0 else _no_band(case, target, par, limit, t0)
        elif not prev:
            sol = _solve_with_fallback(p, case, par, tol, None, max_nodes, None, limit, t0)
        else:
            sol = _step_to(problem, case, par, attr, target, prev, tol, max_nodes, 0, p)
        sol.solve_time = time.perf_counter() - t0
        if attr == "U":
            sol.limit = limit
        sols.append(sol)
        if sol.converged:
            prev = (prev + [(float(target), sol._z, sol._N, _tangent(p, attr, target, sol))])[-2:]
    return sols


def _step_to(problem, case, par, attr, target, prev, tol, max_nodes, depth, p=None):
    if p is None:
        p = _with(problem, attr, target)
    guess, N = _predict(prev, target, p.model.nu_s, log=attr in ("U", "H"))
    sol = _solve_problem(p, case, par, guess, N, tol, max_nodes)
    if sol.converged or depth >= CONTINUATION_HALVINGS:
        return sol
    v1 = prev[-1][0]
    mid = 0.5 * (v1 + target)
    half = _step_to(problem, case, par, attr, mid, prev, tol, max_nodes, depth + 1)
    if not half.converged:
        return sol
    prev2 = (prev + [(mid, half._z, half._N, _tangent(_with(problem, attr, mid), attr, mid, half))])[-2:]
    return _step_to(problem, case, par, attr, target, prev2, tol, max_nodes, depth + 1, p)


def _sweep_sorted(problem, case, params, Us, tol, max_nodes) -> list[Solution]:
    """Continuation through every value of the ascending Us, outwards from the one nearest 1."""
    positive = Us > 0
    k = int(np.argmin(np.where(positive, np.abs(np.log(np.where(positive, Us, 1.0))), np.inf)))
    up = list(range(k, len(Us)))
    down = list(range(k - 1, -1, -1))
    out: list = [None] * len(Us)
    first = _continue(problem, case, params, [Us[i] for i in up], tol, max_nodes)
    for i, sol in zip(up, first):
        out[i] = sol
    start = first[0] if first and first[0].converged else None
    for i, sol in zip(down, _continue(problem, case, params, [Us[i] for i in down], tol, max_nodes, start=start)):
        out[i] = sol
    return out


def _anchors(Us: np.ndarray) -> list[int]:
    """Indices into the ascending, positive Us: the one nearest U = 1, and outwards from it the
    farthest value within ANCHOR_RATIO of the last anchor, up to both ends."""
    k = int(np.argmin(np.abs(np.log(Us))))
    idx = [k]
    i = k
    while i < len(Us) - 1:
        j = max(i + 1, int(np.searchsorted(Us, Us[i] * ANCHOR_RATIO, side="right")) - 1)
        idx.append(j)
        i = j
    i = k
    while i > 0:
        j = min(i - 1, int(np.searchsorted(Us, Us[i] / ANCHOR_RATIO, side="left")))
        idx.append(j)
        i = j
    return idx


def _sweep_batched(problem, case, params, Us, tol, max_nodes) -> list[Solution] | None:
    """The batched sweep of :func:`sweep` over the ascending Us, or None where it does not apply
    (too few points, or an anchor that does not converge: then every point goes by continuation)."""
    limit = _collapse_limit(problem, case)
    U_min = limit.get("U_min", 0.0)
    ok = np.flatnonzero(Us > U_min)
    if len(ok) < BATCH_MIN_POINTS:
        return None
    out: list = [None] * len(Us)
    for i in np.flatnonzero(Us <= U_min):  # U = 0, or a BE band below its minimum velocity
        t0 = time.perf_counter()
        out[i] = _no_shear(case, 0.0, params, t0) if Us[i] == 0 else _no_band(case, float(Us[i]), params, limit, t0)
        out[i].limit = limit
    Uv = Us[ok]
    anchor_idx = _anchors(Uv)
    k0 = anchor_idx[0]
    ups = [i for i in anchor_idx if i >= k0]
    downs = [i for i in anchor_idx if i < k0]
    first = _continue(problem, case, params, [Uv[i] for i in ups], tol, max_nodes)
    start = first[0] if first and first[0].converged else None
    second = _continue(problem, case, params, [Uv[i] for i in downs], tol, max_nodes, start=start)
    anchors = dict(zip(ups + downs, first + second))
    if not all(s.converged and s._lu is not None for s in anchors.values()):
        return None
    for i, sol in anchors.items():
        out[ok[i]] = sol
    # the anchors' states and tangents d z/d ln U, all on the finest anchor mesh
    N = max(s._N for s in anchors.values())
    table = {}
    for i, sol in anchors.items():
        t = _tangent(sol._problem, "U", sol.U, sol)
        if t is None:
            return None
        n0 = sol._N
        table[i] = (math.log(sol.U), resample(sol._z, n0, N), resample(t * sol.U, n0, N), sol)
    marks = sorted(table)
    rest = [i for i in range(len(Uv)) if i not in table]
    if not rest:
        return out
    t0 = time.perf_counter()
    Z = np.empty((len(rest), 2 * N + 4))
    for r, i in enumerate(rest):
        j = int(np.searchsorted(marks, i))
        (s0, z0, d0, _), (s1, z1, d1, _) = table[marks[j - 1]], table[marks[j]]
        # repeated values of U share an anchor's state
        Z[r] = z0 if s1 == s0 else _hermite(s0, z0, d0, s1, z1, d1, math.log(Uv[i]))
    Ur = Uv[rest]
    with np.errstate(all="ignore"):
        Z, done, iters = _newton_batch(problem, Z, Ur, N, tol)
        res = _resolution_batch(problem, Z, N, Ur)
        check, ub, ut = _check_batch(problem, Z, N, Ur)
    passed = done & (res <= tol) & (check <= max(RESIDUAL_FACTOR * tol, RESIDUAL_FLOOR))
    share = (time.perf_counter() - t0) / len(rest)
    for r, i in enumerate(rest):
        p = dataclasses.replace(problem, U=float(Ur[r]))
        if passed[r]:
            sol = _build_solution(p, case, params, Z[r], N, "converged", int(iters[r]), t0, float(res[r]),
                                  slips=(float(ub[r]), float(ut[r])))
            sol.residual = float(check[r])
            sol.solve_time = share  # the stacked iteration's time, shared among its points
        else:  # point by point, by continuation from the nearest anchor (in ln U)
            a = min(marks, key=lambda m: abs(table[m][0] - math.log(Ur[r])))
            asol = table[a][3]
            t_sol = time.perf_counter()
            prev = [(asol.U, asol._z, asol._N, _tangent(asol._problem, "U", asol.U, asol))]
            sol = _step_to(problem, case, params, "U", float(Ur[r]), prev, tol, max_nodes, 0, p)
            sol.solve_time = time.perf_counter() - t_sol
        sol.limit = limit
        out[ok[i]] = sol
    return out
