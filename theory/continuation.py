"""Continuation along a parameter (U, H, psi, or one of the model's): a cubic Hermite predictor
with tangents from the factorised Jacobian and step halving where Newton fails; the fallback
of a single solve (continuation from a velocity where a cold start is reliable); and the
sweeps along U, point by point or batched (one point alone, the others in waves outwards from
it, each wave solved together by one stacked Newton iteration)."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from theory import chebyshev as cheb
from theory import compiled
from theory.collocation import (
    REFINE_FACTOR,
    _check_batch,
    _nodes_needed,
    _resolution_batch,
    _unpack,
    resample,
    resample_stack,
    residual,
)
from theory.newton import (
    NODES_INITIAL,
    NODES_MAX,
    RESIDUAL_FACTOR,
    RESIDUAL_FLOOR,
    _lu_solve,
    _newton_batch,
    _solve_problem,
    _walk,
)
from theory.problem import Problem, _check_tol, _collapse_limit
from theory.solution import TERMINATION_MESSAGES, Solution, _no_band, _no_shear

CONTINUATION_HALVINGS = 5  # a failed continuation step is split at most 2^5 times
ANCHOR_VELOCITIES = (1.0, 0.5, 2.0, 0.3, 3.0, 5.0, 10.0)
FALLBACK_RATIO = 1.2  # continuation from an anchor changes U by at most this factor per step
BATCH_MIN_POINTS = 6    # sweeps of fewer (solvable) points go point by point
WAVES = 3               # a batched sweep plans to cover each side of its start in this many waves
WAVE_GROWTH = 2.0       # ... each wave whose points all pass reaching this factor further in ln U
WAVE_STEP_MIN = 0.02    # ... and each that fails half as far, down to this reach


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
    return dataclasses.replace(sol, limit=limit, solve_time=time.perf_counter() - t0)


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
        sol = dataclasses.replace(sol, solve_time=time.perf_counter() - t0, **({"limit": limit} if attr == "U" else {}))
        sols.append(sol)
        if sol.converged:
            prev = (prev + [(float(target), sol._z, sol._N, _tangent(p, attr, target, sol))])[-2:]
    return sols


def continue_problem(problem: Problem, attr: str, values, *, case: str = "", params: dict | None = None,
                     tol: float = 1e-10, max_nodes: int = NODES_MAX) -> list[Solution]:
    """Solutions of any :class:`~theory.problem.Problem` along one of its parameters, visited in
    the order given: ``attr`` is U, H or psi (of the problem) or e, epsilon, nu_s or
    bed_fraction (of its model).  Continuation with a cubic Hermite predictor and step halving
    where Newton fails, from a cold start at the first value; ``case`` and ``params`` only
    label the solutions.  The lower-level sibling of :func:`theory.solver.continuation`, which
    builds the problem from a case and the paper's parameters."""
    return _continue(problem, case, dict(params or {}), [float(v) for v in values], _check_tol(tol), max_nodes,
                     attr=attr)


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


def _wave(L, solved, edge, side, start, reach):
    """The unsolved indices beyond ``edge`` on ``side`` (+1 or -1) within ``reach`` of ``start``
    in ln U (at least the next one)."""
    out = []
    j = edge + side
    while 0 <= j < len(L) and (not out or abs(L[j] - L[start]) <= reach):
        if not solved[j]:
            out.append(j)
        j += side
    return out


def _sweep_batched(problem, case, params, Us, tol, max_nodes) -> list[Solution] | None:
    """The batched sweep of :func:`sweep` over the ascending Us, or None where it does not apply
    (too few points, or a start that does not converge: then every point goes by continuation).

    One single solve at the value nearest U = 1, then waves outwards in both directions: every
    unsolved point within a distance in ln U of the last solved point on its side, predicted by
    the cubic Hermite extrapolant of the last two there, all solved together by the stacked
    Newton iteration; the distance doubles after a wave whose points all pass and halves after
    one where a point fails, and a point that fails first in its wave is solved alone by
    continuation from the last solved one.  The residual check comes last, over every stacked
    point at once; a point that fails it is solved alone too."""
    limit = _collapse_limit(problem, case)
    U_min = limit.get("U_min", 0.0)
    ok = np.flatnonzero(Us > U_min)
    if len(ok) < BATCH_MIN_POINTS:
        return None
    out: list = [None] * len(Us)
    for i in np.flatnonzero(Us <= U_min):  # U = 0, or a BE band below its minimum velocity
        t0 = time.perf_counter()
        sol = _no_shear(case, 0.0, params, t0) if Us[i] == 0 else _no_band(case, float(Us[i]), params, limit, t0)
        out[i] = dataclasses.replace(sol, limit=limit)
    Uv = Us[ok]
    L = np.log(Uv)
    k0 = int(np.argmin(np.abs(L)))
    t0 = time.perf_counter()
    p0 = _at_U(problem, float(Uv[k0]))
    first = _solve_with_fallback(p0, case, params, tol, None, max_nodes, None, limit, t0)
    t = _tangent(p0, "U", first.U, first) if first.converged else None
    if t is None:
        return None
    singles = {k0: first}        # points solved alone: their Solutions
    stacked = {}                 # points solved together: (z, N, iterations, tail, time share[, check, slips])
    records = {k0: (first.U, first._z, first._N, t)}  # (U, z, N, dz/dU) of every solved point, for the fallbacks
    go = _walked if compiled.setup(problem) is not None else _waves
    go(problem, case, params, Uv, k0, tol, max_nodes, limit, singles, stacked, records)
    # the residual check of every point solved together and not checked yet, one stack per mesh
    for Nc in sorted({v[1] for v in stacked.values() if len(v) == 5}):
        idx = [j for j, v in stacked.items() if v[1] == Nc and len(v) == 5]
        with np.errstate(all="ignore"):
            check, ub, ut = _check_batch(problem, np.array([stacked[j][0] for j in idx]), Nc, Uv[idx])
        for k, j in enumerate(idx):
            stacked[j] += (float(check[k]), float(ub[k]), float(ut[k]))
    bound = max(RESIDUAL_FACTOR * tol, RESIDUAL_FLOOR)
    for Nc in sorted({v[1] for v in stacked.values()}):
        passed = [(j, v) for j, v in sorted(stacked.items()) if v[1] == Nc and v[5] <= bound]
        for (j, _), sol in zip(passed, _converged_stack(problem, case, params, limit, Uv, passed, Nc)):
            out[ok[j]] = sol
    for j in sorted(stacked):
        z, Nz, it, res, share, check, ub, ut = stacked[j]
        if not check <= bound:  # alone, by continuation from the nearest other solved point (in ln U)
            near = min((i for i in records if i != j), key=lambda i: abs(L[i] - L[j]))
            sol = _alone(problem, case, params, float(Uv[j]), [records[near]], tol, max_nodes, limit)
            if sol.status == "residual" and Nz < max_nodes:  # resolved by the tail gauge, not between the nodes
                finer = _resampled(records[near], min(int(math.ceil(Nz * REFINE_FACTOR)), max_nodes))
                again = _alone(problem, case, params, float(Uv[j]), [finer], tol, max_nodes, limit)
                sol = again if again.converged else sol
            out[ok[j]] = sol
    for j, sol in singles.items():
        out[ok[j]] = sol
    return out


def _converged_stack(problem, case, params, limit, Uv, items, N) -> list[Solution]:
    """The Solutions that :func:`theory.solution._build_solution` makes of points solved
    together on N intervals that passed every test, items (j, stacked entry), built from
    stacked arrays."""
    if not items:
        return []
    n1 = N + 1
    Z = np.array([v[0] for _, v in items])
    nu = problem.model.nu_s - np.exp(Z[:, :n1])
    y = Z[:, 2 * n1 + 1:] * cheb.grid(N)[0]
    Q = Z[:, n1:2 * n1].copy()
    msg = TERMINATION_MESSAGES["converged"]
    return [Solution(case=case, U=float(Uv[j]), params=params, status="converged", message=msg,
                     stress_ratio=float(z[2 * n1]), thickness=float(z[2 * n1 + 1]), y=y[k], nu=nu[k], Q=Q[k],
                     slip_bottom=ub, slip_top=ut, iterations=it, nodes=n1, residual=check, resolution=res,
                     solve_time=share, limit=limit, _z=z, _problem=_at_U(problem, float(Uv[j])))
            for k, (j, (z, _, it, res, share, check, ub, ut)) in enumerate(items)]


def _waves(problem, case, params, Uv, k0, tol, max_nodes, limit, singles, stacked, records):
    """The points of a batched sweep in waves (the numpy path): see :func:`_sweep_batched`."""
    L = np.log(Uv)
    M = len(Uv)
    first = singles[k0]
    front = {+1: [records[k0]], -1: [records[k0]]}
    solved = np.zeros(M, dtype=bool)
    solved[k0] = True
    edge = {+1: k0, -1: k0}
    # reaches that cover each side in WAVES waves, each twice as far as the last
    span = {side: abs(L[-1 if side > 0 else 0] - L[k0]) * (1 + 1e-12) for side in (1, -1)}
    step = {side: max(span[side] / (2 ** WAVES - 1), WAVE_STEP_MIN) for side in (1, -1)}
    reach = dict(step)
    N = first._N
    nu_s = problem.model.nu_s
    while True:
        sides = {side: _wave(L, solved, edge[side], side, k0, reach[side]) for side in (+1, -1)}
        wave = sides[+1] + sides[-1]
        if not wave:
            break
        tw = time.perf_counter()
        Z = np.empty((len(wave), 2 * N + 4))
        for r, j in enumerate(wave):
            z, Nz = _predict(front[1 if j > k0 else -1], float(Uv[j]), nu_s, log=True)
            Z[r] = z if Nz == N else resample(z, Nz, N)
        Ur = Uv[wave]
        with np.errstate(all="ignore"):
            N_new = _mesh_for(problem, Z, N, Ur, tol, max_nodes)
            if N_new != N:  # the predicted profiles are not resolved: a finer mesh for this wave on
                Z, N = resample_stack(Z, N, N_new), N_new
            Z, done, iters, T = _newton_batch(problem, Z, Ur, N, tol)
            res = _resolution_batch(problem, Z, N, Ur)
            passed = done & (res <= tol)
            Nr = np.full(len(wave), N)
            under = np.flatnonzero(done & (res > tol))
            N_new = _mesh_for(problem, Z[under], N, Ur[under], tol, max_nodes) if under.size else N
            if N_new != N:  # converged but not resolved: once more on a finer mesh
                Zu = resample_stack(Z[under], N, N_new)
                Zu, du, iu, Tu = _newton_batch(problem, Zu, Ur[under], N_new, tol)
                ru = _resolution_batch(problem, Zu, N_new, Ur[under])
                N = N_new
                Z, T = list(Z), list(T)  # rows on two meshes
                for k, r in enumerate(under):
                    Z[r], T[r], iters[r], res[r], Nr[r] = Zu[k], Tu[k], iters[r] + iu[k], ru[k], N_new
                    passed[r] = du[k] and ru[k] <= tol
        share = (time.perf_counter() - tw) / len(wave)
        r = 0
        for side in (+1, -1):
            idx = sides[side]
            rows = range(r, r + len(idx))
            r += len(idx)
            clean = True
            for k, j in zip(rows, idx):
                if not (clean and passed[k]):
                    clean = False
                    continue
                rec = (float(Uv[j]), Z[k], int(Nr[k]), T[k])
                stacked[j] = (Z[k], int(Nr[k]), int(iters[k]), float(res[k]), share)
                records[j] = rec
                front[side] = [front[side][-1], rec]
                solved[j] = True
                edge[side] = j
            if clean:
                step[side] *= WAVE_GROWTH
                reach[side] += step[side]
                continue
            step[side] = max(0.5 * step[side], WAVE_STEP_MIN)
            reach[side] = abs(L[edge[side]] - L[k0]) + step[side]
            j = idx[0]
            if solved[j]:
                continue
            # the first point of the wave failed: alone, by continuation from the last solved one
            rec = _kept_alone(j, _alone(problem, case, params, float(Uv[j]), front[side], tol, max_nodes, limit),
                              singles, records)
            solved[j] = True
            edge[side] = j
            if rec is not None:
                front[side] = [front[side][-1], rec]


def _walked(problem, case, params, Uv, k0, tol, max_nodes, limit, singles, stacked, records):
    """The points of a batched sweep by the compiled path: on each side of the start, one point
    after another by :func:`theory.newton._walk` (each predicted from the last two solved),
    on a finer mesh from the first point whose coefficient tail is above tol on, and a point
    that does not converge solved alone by continuation (step halving) from the last solved."""
    for side in (+1, -1):
        idx = list(range(k0 + 1, len(Uv))) if side > 0 else list(range(k0 - 1, -1, -1))
        front = [records[k0]]
        N = records[k0][2]
        pos, guess, extra = 0, None, 0
        while pos < len(idx):
            if any(r[2] != N for r in front):  # the front on this mesh
                front = [r if r[2] == N else _resampled(r, N) for r in front]
            tw = time.perf_counter()
            with np.errstate(all="ignore"):
                Z, T, iters, res, chk, k, code = _walk(problem, Uv[idx[pos:]], front, N, tol, guess)
            share = (time.perf_counter() - tw) / (k + (code != 0))
            for r in range(k):
                j = idx[pos + r]
                rec = (float(Uv[j]), Z[r], N, T[r])
                stacked[j] = (Z[r], N, int(iters[r]) + (extra if r == 0 else 0), float(res[r]), share,
                              float(chk[r, 0]), float(chk[r, 1]), float(chk[r, 2]))
                records[j] = rec
                front = [front[-1], rec]
            if k:
                extra = 0
            pos += k
            guess = None
            if code == 0:
                break
            j = idx[pos]
            if code == 2:  # converged but not resolved: again on a finer mesh, from that state
                N_new = _finer(problem, Z[k], N, tol, max_nodes)
                if N_new > N:
                    guess = resample_stack(Z[k:k + 1], N, N_new)[0]
                    extra += int(iters[k])
                    N = N_new
                    continue
            rec = _kept_alone(j, _alone(problem, case, params, float(Uv[j]), front, tol, max_nodes, limit),
                              singles, records)
            pos += 1
            extra = 0
            if rec is not None:
                front = [front[-1], rec]
                N = max(N, rec[2])


def _kept_alone(j, sol, singles, records):
    """Keep point j of a batched sweep, solved alone as ``sol``, in ``singles``; where it converged
    with a tangent along U, also its record (U, z, N, dz/dU) in ``records``, which is returned
    (else None)."""
    singles[j] = sol
    if sol.converged and sol._lu is not None:
        tj = _tangent(sol._problem, "U", sol.U, sol)
        if tj is not None:
            records[j] = (sol.U, sol._z, sol._N, tj)
            return records[j]
    return None


def _resampled(record, N):
    """A solved point's (U, z, N, dz/dU) on N intervals."""
    U, z, Nz, t = record
    zt = resample_stack(np.vstack((z, t)), Nz, N)
    return U, zt[0], N, zt[1]


def _mesh_for(problem, Z, N, U, tol, max_nodes) -> int:
    """N for a stack of states on N intervals: N where their Chebyshev tails are below tol, else
    the finest that :func:`theory.collocation._nodes_needed` asks for (at least N + 4, at most
    2N and max_nodes)."""
    res = _resolution_batch(problem, Z, N, U)
    over = np.flatnonzero(~(res <= tol))
    if not over.size:
        return N
    return _finer(problem, Z[int(np.argmax(np.where(res <= tol, -np.inf, np.nan_to_num(res, nan=np.inf))))], N, tol,
                  max_nodes)


def _finer(problem, z, N, tol, max_nodes) -> int:
    """The N that :func:`theory.collocation._nodes_needed` asks for a state on N intervals whose
    tail is above tol: at least N + 4, at most 2N and max_nodes."""
    return min(max(N + 4, min(_nodes_needed(problem, z, N, tol), 2 * N)), max(N, max_nodes))


def _at_U(problem: Problem, U: float) -> Problem:
    return Problem(problem.model, problem.bottom, problem.top, U, problem.H)


def _alone(problem, case, params, U, prev, tol, max_nodes, limit) -> Solution:
    """One point by continuation from ``prev`` (the last one or two solved points), timed."""
    t0 = time.perf_counter()
    sol = _step_to(problem, case, params, "U", U, prev, tol, max_nodes, 0, _at_U(problem, U))
    return dataclasses.replace(sol, solve_time=time.perf_counter() - t0, limit=limit)
