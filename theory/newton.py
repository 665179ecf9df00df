"""Newton's method for the collocation system: damped (affine-invariant, Deuflhard) with chord
steps near convergence for one state, full steps for a stack of states; and the adaptive
solve that raises N until the Chebyshev coefficients decay, then checks the residual."""

from __future__ import annotations

import functools
import math
import time

import numpy as np

from theory import chebyshev as cheb
from theory import compiled_newton, pieces
from theory.collocation import (
    FLUX_FLOOR,
    _compiled_operands,
    _flux_scale,
    _flux_scales,
    _nodes_needed,
    _residual_check,
    _resolution,
    cold_guess,
    resample,
    residual,
    to_nu,
)
from theory.problem import Problem, _check_tol
from theory.solution import TERMINATION_MESSAGES, Solution, _build_solution

# Tuning constants of the Newton iteration and the mesh refinement, in one place.
NODES_INITIAL = 16        # Lobatto intervals for a cold start
NODES_MAX = 384           # give up refining beyond this (status "resolution")
NODES_ACROSS_KINK = 160   # ... or beyond this where nu crosses a kink of g0 (algebraic convergence)
MAX_ITER = 40             # Newton iterations per resolution level
DAMPING_MIN = 1.0 / 1024  # smallest damping factor before declaring failure
FULL_STEP_BELOW = 1e-3    # scaled Newton steps this small are taken without a damping test
CHORD_CONTRACTION = 0.2   # chord steps (reused Jacobian) go on while each is 5x smaller than the last
STOP_FACTOR = 0.1         # ... and stop once the error they leave is estimated below 0.1 tol
ROUNDOFF_STEP = 1e-6      # profile steps below this that no longer shrink are taken as roundoff
FRACTION_TO_BOUNDARY = 0.9  # a damped step stops this fraction of the way to nu = 0, s = 0 or delta = 0
RESIDUAL_FACTOR = 1e3     # residual check passes below RESIDUAL_FACTOR * tol ...
RESIDUAL_FLOOR = 1e-9     # ... or below this floor, whichever is larger
MAX_LOG_STEP = 2.0  # a damped step changes nu_s - nu by at most a factor e^2
BATCH_MAX_ITER = 8      # full Newton steps for the stacked points before they go point by point
BATCH_FULL_STEP = 0.2   # the largest (scaled) full step a stacked point may take; each must contract


def _scales(problem, z, N):
    """Scales of the unknowns for the step norm: w absolutely (a relative change of nu_s - nu),
    Q against the flux scale, s and delta relatively."""
    sc = np.empty_like(z)
    sc[:N + 1] = 1.0
    sc[N + 1:2 * N + 2] = _flux_scale(problem, z, N)
    sc[-2] = abs(z[-2])
    sc[-1] = abs(z[-1])
    return sc


def _max_step(problem, z, dz, N):
    """Largest alpha in (0, 1] that keeps nu > 0, s > 0, delta > 0 (fraction to boundary) and
    changes w = ln(nu_s - nu) by at most MAX_LOG_STEP."""
    n1 = N + 1
    w, dw = z[:n1], dz[:n1]
    alpha = 1.0
    big = float(np.abs(dw).max())
    if big > MAX_LOG_STEP:
        alpha = MAX_LOG_STEP / big
    up = dw > 0  # nu > 0  <=>  w < ln(nu_s)
    if up.any():
        room = (problem.model._w_empty - w[up]) / dw[up]
        alpha = min(alpha, FRACTION_TO_BOUNDARY * float(room.min()))
    for k in (-2, -1):  # s and delta
        if dz[k] < 0:
            alpha = min(alpha, FRACTION_TO_BOUNDARY * z[k] / -dz[k])
    return alpha


@functools.cache
def _lapack():
    """LAPACK's getrf and getrs for double arrays (scipy loads at the first solve)."""
    import scipy.linalg
    return scipy.linalg.get_lapack_funcs(("getrf", "getrs"), (np.empty((2, 2)),))


def _factor(Jm):
    """LU factors of the Newton matrix (LAPACK getrf, without scipy's per-call checks), or
    None if it is singular or not finite."""
    lu, piv, info = _lapack()[0](Jm)
    if info != 0 or not np.isfinite(lu).all():
        return None
    return lu, piv


def _lu_solve(lu, b):
    x, info = _lapack()[1](lu[0], lu[1], b)
    return x


def _fresh_step(problem: Problem, z: np.ndarray, N: int, sc: np.ndarray):
    """The residual and Jacobian at ``z``, the Jacobian's LU factors, the Newton step and its
    largest component over the scales ``sc``: ``(R, Jm, lu, dz, norm)``, with ``lu``, ``dz``
    and ``norm`` None if the Jacobian is singular."""
    R, Jm = residual(problem, z, N)
    lu = _factor(Jm)
    if lu is None:
        return R, Jm, None, None, None
    dz = -_lu_solve(lu, R)
    return R, Jm, lu, dz, float((np.abs(dz) / sc).max())


_STATUSES = ("converged", "singular", "out_of_domain", "max_iterations")  # the codes of compiled_newton.newton


def newton(problem: Problem, z0: np.ndarray, N: int, tol: float, max_iter: int = MAX_ITER):
    """Damped Newton iteration with chord steps near convergence.

    Far from the solution each step gets a fresh Jacobian and affine-invariant damping
    (accepted when the simplified Newton correction shrinks).  Once the scaled steps are small,
    the factorised Jacobian is reused (chord steps) while they contract by CHORD_CONTRACTION.
    Returns ``(z, status, iterations, lu)``; ``lu`` factorises a Jacobian near ``z``.  The
    compiled path (:func:`theory.compiled_newton.newton`) runs it where it applies.
    """
    operands = _compiled_operands(problem, N)
    if operands is not None:
        z, status, it, LU, piv, factored, ok = compiled_newton.kernels().newton(
            np.ascontiguousarray(z0, dtype=float), float(problem.U), *operands, tol, max_iter,
            FULL_STEP_BELOW, CHORD_CONTRACTION, STOP_FACTOR, ROUNDOFF_STEP, DAMPING_MIN, MAX_LOG_STEP,
            FRACTION_TO_BOUNDARY, FLUX_FLOOR)
        if ok:
            return z, _STATUSES[status], it, ((LU, piv.astype(np.int32)) if factored else None)
    z = z0.copy()
    R, Jm = residual(problem, z, N)
    if not np.isfinite(R).all():
        return z, "out_of_domain", 0, None
    lu, fresh, prev = None, True, math.inf
    for it in range(1, max_iter + 1):
        if fresh:
            lu = _factor(Jm)
            if lu is None:
                return z, "singular", it, None
        dz = -_lu_solve(lu, R)
        sc = _scales(problem, z, N)
        norm = float((np.abs(dz) / sc).max())
        if not fresh and not norm <= CHORD_CONTRACTION * prev:
            R, Jm, lu, dz, norm = _fresh_step(problem, z, N, sc)
            fresh = True
            if lu is None:
                return z, "singular", it, None
        if not math.isfinite(norm):
            return z, "singular", it, lu
        if norm < FULL_STEP_BELOW and float(z[:N + 1].max()) + 2.0 * norm < problem.model._w_empty:
            alpha = 1.0  # |dw|, |ds/s|, |ddelta/delta| <= norm: every bound of _max_step is over twice as far
        else:
            alpha = min(1.0, _max_step(problem, z, dz, N))
        if alpha == 1.0 and norm < FULL_STEP_BELOW:
            z = z + dz
            if norm < tol:
                return z, "converged", it, lu
            # the error left after this step is about theta/(1 - theta) times it, theta the
            # contraction of the last two steps (Hairer & Wanner's stopping rule for simplified
            # Newton): stop when that is well below tol, without computing the next step
            theta = norm / prev  # prev is inf after a damped step or at the start: no estimate
            if 0.0 < theta < CHORD_CONTRACTION and theta * norm / (1.0 - theta) < STOP_FACTOR * tol:
                return z, "converged", it, lu
            # at roundoff: the profile steps have stopped shrinking near jamming, where the
            # conditioning limits w, while s and delta are already converged
            if (fresh and norm < ROUNDOFF_STEP and norm > CHORD_CONTRACTION * prev
                    and max(abs(dz[-2] / sc[-2]), abs(dz[-1] / sc[-1])) < tol):
                return z, "converged", it, lu
            prev = norm
            R, _ = residual(problem, z, N, jacobian=False)
            fresh = False
            if not np.isfinite(R).all():
                return z, "out_of_domain", it, lu
            continue
        if not fresh:  # a large step: take it with the Jacobian of this point
            R, Jm, lu, dz, norm = _fresh_step(problem, z, N, sc)
            if lu is None:
                return z, "singular", it, None
            alpha = min(1.0, _max_step(problem, z, dz, N))
        while True:
            if alpha < DAMPING_MIN:
                status = "out_of_domain" if _max_step(problem, z, dz, N) < DAMPING_MIN else "max_iterations"
                return z, status, it, lu
            trial = z + alpha * dz
            with np.errstate(all="ignore"):  # a full step is usually taken: its Jacobian with it
                Rt, Jt = residual(problem, trial, N, jacobian=alpha == 1.0)
            if np.isfinite(Rt).all():
                dbar = _lu_solve(lu, Rt)
                if float((np.abs(dbar) / sc).max()) <= (1.0 - alpha / 4.0) * norm:
                    break
            alpha /= 2.0
        z = trial
        R, Jm = (Rt, Jt) if Jt is not None else residual(problem, z, N)
        fresh, prev = True, math.inf
    return z, "max_iterations", max_iter, lu


def _stack_norms(Za, dZ, N, U):
    """The scaled step norm of :func:`newton` for each of a stack of states and steps."""
    n1 = N + 1
    qs = _flux_scales(Za, N, U)
    return np.maximum(np.maximum(np.abs(dZ[:, :n1]).max(axis=1), np.abs(dZ[:, n1:2 * n1]).max(axis=1) / qs),
                      np.maximum(np.abs(dZ[:, 2 * n1] / Za[:, 2 * n1]), np.abs(dZ[:, 2 * n1 + 1] / Za[:, 2 * n1 + 1])))


def _factor_steps(J, R, rows, lus, dZ):
    """LU factors of the stacked Jacobians J (one per row of ``rows``) into ``lus`` and the
    Newton steps -J^(-1) R into dZ; a singular or non-finite matrix gets a NaN step."""
    getrf, getrs = _lapack()
    for k, i in enumerate(rows):
        lu, piv, info = getrf(J[k])
        if info != 0:
            lus[i] = None
            dZ[k] = np.nan
            continue
        lus[i] = (lu, piv)
        dZ[k] = -getrs(lu, piv, R[k])[0]


def _newton_batch(problem: Problem, Z: np.ndarray, U: np.ndarray, N: int, tol: float):
    """Full Newton steps, with a fresh Jacobian each, for a stack of states of problems that
    differ only in U; stops each by the tests of :func:`newton`.  A point whose step is not
    small, not finite or not contracting is dropped (done False) for the caller to redo.
    Returns (Z, done, iterations, T) with T the tangents dz/dU of the points done (from their
    last factorised Jacobian; NaN rows elsewhere)."""
    B, n = Z.shape
    n1 = N + 1
    Z = Z.copy()
    done = np.zeros(B, dtype=bool)
    iters = np.zeros(B, dtype=int)
    prev = np.full(B, np.inf)
    lus: list = [None] * B
    act = np.arange(B)
    w_empty = problem.model._w_empty
    for it in range(1, BATCH_MAX_ITER + 1):
        if not act.size:
            break
        Za, Ua = Z[act], U[act]
        dZ = np.empty_like(Za)
        R, J = residual(problem, Za, N, U=Ua)
        _factor_steps(J, R, act, lus, dZ)
        norm = _stack_norms(Za, dZ, N, Ua)
        good = (norm < BATCH_FULL_STEP) & (Za[:, :n1].max(axis=1) + 2.0 * norm < w_empty) & (norm < prev[act])
        theta = norm / prev[act]
        conv = good & ((norm < tol) | ((theta > 0) & (theta < CHORD_CONTRACTION)
                                       & (theta * norm / (1.0 - theta) < STOP_FACTOR * tol)))
        Z[act[good]] = Za[good] + dZ[good]
        iters[act] = it
        prev[act] = norm
        done[act[conv]] = True
        act = act[good & ~conv]
    T = np.full((B, n), np.nan)
    e = np.zeros(n)
    e[2 * N + 2] = 1.0  # dR/dU = -e on the velocity row, so dz/dU = J^(-1) e
    getrs = _lapack()[1]
    for i in np.flatnonzero(done):
        T[i] = getrs(*lus[i], e)[0]
    return Z, done, iters, T


def _walk(problem: Problem, targets: np.ndarray, front: list, N: int, tol: float, guess=None):
    """Continuation through the velocities ``targets`` in turn by the compiled kernel
    (:func:`theory.compiled_newton.walk`), from ``front``, the last one or two solved points as
    (U, z, N, dz/dU) on N intervals; the first point from ``guess`` where it is given.
    Returns (Z, T, iterations, tails, checks, points solved, code): code 0 where every point
    passed, 1 where the next one did not converge, 2 where it converged with its coefficient
    tail above tol (its state the row reached); checks the rows (residual check, slip at the
    bottom, at the top) of the points that passed; None where the compiled path does not apply."""
    operands = _compiled_operands(problem, N)
    if operands is None:
        return None
    (v0, z0, _, t0), (v1, z1, _, t1) = front[0], front[-1]
    return compiled_newton.kernels().walk(
        np.ascontiguousarray(targets, dtype=float), v0, z0, t0, v1, z1, t1, len(front) == 2,
        z1 if guess is None else guess, guess is not None, *operands, cheb.tail_matrix(N),
        cheb.check_grid_stacked(N)[1], tol,
        BATCH_MAX_ITER, BATCH_FULL_STEP, CHORD_CONTRACTION, STOP_FACTOR, FULL_STEP_BELOW, FLUX_FLOOR)


def solve_problem(problem: Problem, tol: float = 1e-10, nodes: int = NODES_INITIAL, max_nodes: int = NODES_MAX,
                  max_iter: int = MAX_ITER, guess: np.ndarray | None = None, case: str = "") -> Solution:
    """Solve any :class:`Problem` (any pair of boundaries) from a cold start or a state vector."""
    return _solve_problem(problem, case, {}, guess, nodes, _check_tol(tol), max_nodes, max_iter)


def _solve_problem(problem: Problem, case: str, params: dict, z0: np.ndarray | None, N0: int,
                   tol: float, max_nodes: int = NODES_MAX, max_iter: int = MAX_ITER) -> Solution:
    """Newton at N, then raise N until the coefficients decay; then the residual check."""
    t0 = time.perf_counter()
    N = N0
    z = cold_guess(problem, N) if z0 is None else z0
    total = 0
    tried_pieces = False
    with np.errstate(all="ignore"):
        while True:
            z, status, iters, lu = newton(problem, z, N, tol, max_iter)
            total += iters
            if status != "converged":
                return _build_solution(problem, case, params, z, N, status, total, t0)
            res = _resolution(problem, z, N)
            if res <= tol:
                break
            nu = to_nu(problem, z[:N + 1])
            kinks = [k for k in getattr(problem.model.g0_form, "kinks", ()) if nu.min() < k < nu.max()]
            if kinks and not tried_pieces:  # split the gap where nu crosses the kink
                tried_pieces = True
                sol = pieces.solve(problem, case, params, z, N, tol, kinks[0], max_nodes, t0, total, lu,
                                   max(RESIDUAL_FACTOR * tol, RESIDUAL_FLOOR))
                if sol is not None:
                    return sol
            cap = min(max_nodes, NODES_ACROSS_KINK) if kinks else max_nodes
            if N >= cap:
                msg = (f"{TERMINATION_MESSAGES['resolution']} Coefficient tail {res:.1e} > tol {tol:.0e} at "
                       f"{N + 1} nodes.")
                if kinks:
                    msg += (f" The profile crosses nu = {kinks[0]:g}, where g0 is only once continuously "
                            f"differentiable (the errata's blend), so the series converges only algebraically, "
                            f"and the piecewise solve split at the crossing did not converge; a looser tol is "
                            f"reachable.")
                return _build_solution(problem, case, params, z, N, "resolution", total, t0, res, message=msg)
            N_new = min(cap, max(N + 4, min(_nodes_needed(problem, z, N, tol), 2 * N)))
            z, N = resample(z, N, N_new), N_new
        check, ub, ut = _residual_check(problem, z, N)
    limit = max(RESIDUAL_FACTOR * tol, RESIDUAL_FLOOR)
    status = "converged" if check <= limit else "residual"
    msg = None if status == "converged" else f"{TERMINATION_MESSAGES['residual']} Residual {check:.1e} > {limit:.0e}."
    return _build_solution(problem, case, params, z, N, status, total, t0, res, lu=lu, message=msg,
                           slips=(ub, ut) if status == "converged" else None, residual=check)
