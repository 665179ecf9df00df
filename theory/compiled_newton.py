"""The Newton iterations of the optional compiled path (see :mod:`theory.compiled`): a small
dense LU, the damped Newton iteration of :func:`theory.newton.newton` for one state, and the
continuation along U of a batched sweep (:func:`walk`: one point after another, each predicted
from the last two and solved by Newton steps with chord steps near convergence)."""

from __future__ import annotations

import math

import numpy as np

from theory.compiled import _check_one, _flux_scale, _kernel, _residual, _resolution_one, kernels

__all__ = ["kernels"]  # the compiled kernels, this module's among them


@_kernel(reassociate=True)
def _lu(A, piv):
    """LU factors with partial pivoting of A, in place (LAPACK getrf's layout, pivots 0-based);
    False if a pivot is zero or not finite."""
    n = A.shape[0]
    tmp = np.empty(n)
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            v = abs(A[i, k])
            if v > big:
                big, p = v, i
        piv[k] = p
        if not (big > 0.0) or not math.isfinite(big):
            return False
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        inv = 1.0 / A[k, k]
        m = n - k - 1
        for j in range(m):  # the pivot row apart, so that the updates below vectorise
            tmp[j] = A[k, k + 1 + j]
        i = k + 1
        while i + 3 < n:  # four rows at a time: each element of the pivot row loaded once for all
            f0 = A[i, k] * inv
            f1 = A[i + 1, k] * inv
            f2 = A[i + 2, k] * inv
            f3 = A[i + 3, k] * inv
            A[i, k], A[i + 1, k], A[i + 2, k], A[i + 3, k] = f0, f1, f2, f3
            r0, r1, r2, r3 = A[i, k + 1:], A[i + 1, k + 1:], A[i + 2, k + 1:], A[i + 3, k + 1:]
            for j in range(m):
                t = tmp[j]
                r0[j] -= f0 * t
                r1[j] -= f1 * t
                r2[j] -= f2 * t
                r3[j] -= f3 * t
            i += 4
        while i < n:
            f = A[i, k] * inv
            A[i, k] = f
            r = A[i, k + 1:]
            for j in range(m):
                r[j] -= f * tmp[j]
            i += 1
    return True


@_kernel(reassociate=True)
def _lu_solve(A, piv, b, out):
    """x = A^(-1) b from the factors of :func:`_lu` into ``out``."""
    n = A.shape[0]
    for i in range(n):
        out[i] = b[i]
    for k in range(n):
        p = piv[k]
        if p != k:
            out[k], out[p] = out[p], out[k]
    for i in range(n):
        v = out[i]
        for j in range(i):
            v -= A[i, j] * out[j]
        out[i] = v
    for i in range(n - 1, -1, -1):
        v = out[i]
        for j in range(i + 1, n):
            v -= A[i, j] * out[j]
        out[i] = v / A[i, i]


@_kernel
def _scaled_step(z, N, U, LU, piv, R, dz, flux_floor):
    """dz = -J^(-1) R from the factors of J, and its largest component over the scales of
    :func:`theory.newton._scales` (NaN where one is not finite)."""
    n = z.shape[0]
    n1 = N + 1
    _lu_solve(LU, piv, R, dz)
    qs = _flux_scale(z, N, U, flux_floor)
    norm = 0.0
    for j in range(n):
        dz[j] = -dz[j]
        v = abs(dz[j]) / qs if n1 <= j < 2 * n1 else abs(dz[j]) / (abs(z[j]) if j >= 2 * n1 else 1.0)
        if not (v <= norm):
            if not math.isfinite(v):
                return np.nan
            norm = v
    return norm


@_kernel
def _max_step(z, dz, N, w_empty, max_log_step, fraction):
    """:func:`theory.newton._max_step`."""
    n1 = N + 1
    alpha = 1.0
    big = 0.0
    for j in range(n1):
        big = max(big, abs(dz[j]))
    if big > max_log_step:
        alpha = max_log_step / big
    room = np.inf
    for j in range(n1):
        if dz[j] > 0:
            room = min(room, (w_empty - z[j]) / dz[j])
    if room < np.inf:
        alpha = min(alpha, fraction * room)
    for k in (2 * n1, 2 * n1 + 1):
        if dz[k] < 0:
            alpha = min(alpha, fraction * z[k] / -dz[k])
    return alpha


@_kernel
def _finite(R):
    for v in R:
        if not math.isfinite(v):
            return False
    return True


@_kernel
def _workspace(n, n1):
    """The arrays of a Newton iteration on one state of n unknowns (n1 nodes): (LU, piv, R, dz,
    work) for the factors and pivots of the Jacobian, the residual, the step and the scratch of
    :func:`theory.compiled._residual`."""
    return np.empty((n, n)), np.empty(n, dtype=np.int64), np.empty(n), np.empty(n), np.empty((9, n1))


@_kernel
def _fresh(z, U, N, P, PD, W, c, kinds, wc, closure, R, LU, piv, dz, work, flux_floor):
    """The residual, Jacobian and its factors at z, and the Newton step with its norm; (ok,
    factored, norm) with ok False where the paper's formulas do not hold at a node."""
    if not _residual(z, U, N, P, PD, W, c, kinds, wc, closure, True, R, LU, work):
        return False, False, np.nan
    if not _lu(LU, piv):
        return True, False, np.nan
    return True, True, _scaled_step(z, N, U, LU, piv, R, dz, flux_floor)


@_kernel
def newton(z0, U, N, P, PD, W, c, kinds, wc, closure, tol, max_iter, full_below, contraction, stop, roundoff,
           damping_min, max_log_step, fraction, flux_floor):
    """:func:`theory.newton.newton` for one state: damped Newton (affine-invariant) with chord
    steps near convergence, step for step.  Returns (z, status, iterations, LU, piv, factored,
    ok): status 0 converged, 1 singular, 2 out of domain, 3 the iterations spent; LU and piv
    the factors of a Jacobian near z where ``factored``; ok False where the paper's formulas
    stop holding at a node (the caller then runs the numpy path from the start)."""
    n = z0.shape[0]
    n1 = N + 1
    w_empty = c[18]
    z = z0.copy()
    LU, piv, R, dz, work = _workspace(n, n1)
    trial, Rt, dbar = np.empty(n), np.empty(n), np.empty(n)  # a damped step's trial state, its residual and step
    Jt = np.empty((n, n))  # a Jacobian before it is factored into LU
    if not _residual(z, U, N, P, PD, W, c, kinds, wc, closure, True, R, Jt, work):
        return z, 2, 0, LU, piv, False, False
    if not _finite(R):
        return z, 2, 0, LU, piv, False, True
    have_J = True  # Jt holds the Jacobian at z, not yet factored
    fresh = True
    factored = False
    prev = np.inf
    qs = 0.0
    for it in range(1, max_iter + 1):
        if fresh and have_J:
            LU[:, :] = Jt
            have_J = False
            factored = _lu(LU, piv)
            if not factored:
                return z, 1, it, LU, piv, False, True
        qs = _flux_scale(z, N, U, flux_floor)
        norm = _scaled_step(z, N, U, LU, piv, R, dz, flux_floor)
        if not fresh and not norm <= contraction * prev:
            ok, factored, norm = _fresh(z, U, N, P, PD, W, c, kinds, wc, closure, R, LU, piv, dz, work, flux_floor)
            if not ok:
                return z, 2, it, LU, piv, False, False
            fresh = True
            if not factored:
                return z, 1, it, LU, piv, False, True
        if not math.isfinite(norm):
            return z, 1, it, LU, piv, factored, True
        wmax = -np.inf
        for j in range(n1):
            wmax = max(wmax, z[j])
        if norm < full_below and wmax + 2.0 * norm < w_empty:
            alpha = 1.0
        else:
            alpha = min(1.0, _max_step(z, dz, N, w_empty, max_log_step, fraction))
        if alpha == 1.0 and norm < full_below:
            sd = max(abs(dz[n - 2] / z[n - 2]), abs(dz[n - 1] / z[n - 1]))  # against s and delta before the step
            for j in range(n):
                z[j] += dz[j]
            if norm < tol:
                return z, 0, it, LU, piv, True, True
            theta = norm / prev
            if 0.0 < theta < contraction and theta * norm / (1.0 - theta) < stop * tol:
                return z, 0, it, LU, piv, True, True
            if (fresh and norm < roundoff and norm > contraction * prev
                    and sd < tol):
                return z, 0, it, LU, piv, True, True
            prev = norm
            if not _residual(z, U, N, P, PD, W, c, kinds, wc, closure, False, R, Jt, work):
                return z, 2, it, LU, piv, False, False
            fresh = False
            if not _finite(R):
                return z, 2, it, LU, piv, True, True
            continue
        if not fresh:  # a large step: take it with the Jacobian of this point
            ok, factored, norm = _fresh(z, U, N, P, PD, W, c, kinds, wc, closure, R, LU, piv, dz, work, flux_floor)
            if not ok:
                return z, 2, it, LU, piv, False, False
            if not factored:
                return z, 1, it, LU, piv, False, True
            alpha = min(1.0, _max_step(z, dz, N, w_empty, max_log_step, fraction))
        while True:
            if alpha < damping_min:
                status = 2 if _max_step(z, dz, N, w_empty, max_log_step, fraction) < damping_min else 3
                return z, status, it, LU, piv, True, True
            for j in range(n):
                trial[j] = z[j] + alpha * dz[j]
            full = alpha == 1.0
            if not _residual(trial, U, N, P, PD, W, c, kinds, wc, closure, full, Rt, Jt, work):
                return z, 2, it, LU, piv, False, False
            if _finite(Rt):
                _lu_solve(LU, piv, Rt, dbar)
                big = 0.0
                for j in range(n):
                    sc = 1.0 if j < n1 else (qs if j < 2 * n1 else abs(z[j]))
                    v = abs(dbar[j]) / sc
                    if not (v <= big):
                        big = v if math.isfinite(v) else np.inf
                if big <= (1.0 - alpha / 4.0) * norm:
                    break
            alpha /= 2.0
        for j in range(n):
            z[j] = trial[j]
            R[j] = Rt[j]
        if not full:
            if not _residual(z, U, N, P, PD, W, c, kinds, wc, closure, True, R, Jt, work):
                return z, 2, it, LU, piv, False, False
        have_J = True
        fresh, prev = True, np.inf
    return z, 3, max_iter, LU, piv, factored, True


@_kernel
def _point_newton(z, U, N, P, PD, W, c, kinds, wc, closure, tol, max_iter, full_step, contraction, stop,
                  chord_below, flux_floor, LU, piv, R, dz, work):
    """Newton's method for one state z, in place: a fresh Jacobian at each step but for chord
    steps (the last factors again) once the steps are below ``chord_below``, while each
    contracts by ``contraction``; every step full, small (below ``full_step``), inside
    nu > 0 and shrinking, and the stopping tests of :func:`theory.newton.newton`.  Returns
    (converged, iterations); LU holds the factors of the last Jacobian."""
    n = z.shape[0]
    n1 = N + 1
    w_empty = c[18]
    prev = np.inf
    factored = False
    for it in range(1, max_iter + 1):
        norm = np.nan
        if factored and prev < chord_below:
            if not _residual(z, U, N, P, PD, W, c, kinds, wc, closure, False, R, LU, work):
                return False, it
            norm = _scaled_step(z, N, U, LU, piv, R, dz, flux_floor)
        if not (norm <= contraction * prev):
            if not _residual(z, U, N, P, PD, W, c, kinds, wc, closure, True, R, LU, work):
                return False, it
            factored = _lu(LU, piv)
            if not factored:
                return False, it
            norm = _scaled_step(z, N, U, LU, piv, R, dz, flux_floor)
        wmax = -np.inf
        for j in range(n1):
            wmax = max(wmax, z[j])
        if not (norm < full_step and wmax + 2.0 * norm < w_empty and norm < prev):
            return False, it
        theta = norm / prev
        for j in range(n):
            z[j] += dz[j]
        if norm < tol or (theta > 0.0 and theta < contraction and theta * norm / (1.0 - theta) < stop * tol):
            return True, it
        prev = norm
    return False, max_iter


@_kernel
def _predict(out, v0, z0, t0, v1, z1, t1, two, target, w_empty, N):
    """The predictor of :func:`theory.continuation._predict` along U (in ln U): the cubic
    Hermite extrapolant of (v0, z0, t0) and (v1, z1, t1), or the tangent line from the second
    where not ``two``; z1 itself where the prediction leaves s > 0, delta > 0, nu > 0."""
    n = out.shape[0]
    if two:
        l0 = math.log(v0)
        D = math.log(v1) - l0
        tau = (math.log(target) - l0) / D
        tau2 = tau * tau
        tau3 = tau2 * tau
        h00 = 2 * tau3 - 3 * tau2 + 1
        h10 = (tau3 - 2 * tau2 + tau) * D * v0
        h01 = 3 * tau2 - 2 * tau3
        h11 = (tau3 - tau2) * D * v1
        for j in range(n):
            out[j] = h00 * z0[j] + h10 * t0[j] + h01 * z1[j] + h11 * t1[j]
    else:
        h = math.log(target / v1) * v1
        for j in range(n):
            out[j] = z1[j] + h * t1[j]
    bad = not (out[2 * N + 2] > 0.0 and out[2 * N + 3] > 0.0)
    for j in range(N + 1):
        if not (out[j] < w_empty):
            bad = True
    if bad:
        for j in range(n):
            out[j] = z1[j]


@_kernel
def walk(targets, v0, z0, t0, v1, z1, t1, two, guess, use_guess, N, P, PD, W, c, kinds, wc, closure, Tt, E2, tol,
         max_iter, full_step, contraction, stop, chord_below, flux_floor):
    """Continuation through the velocities ``targets`` in turn, one point after another: each
    predicted from the last two solved (at first (v0, z0, t0) and (v1, z1, t1), or the second
    alone where not ``two``; the first from ``guess`` where ``use_guess``), solved by
    :func:`_point_newton` and gauged by the coefficient tail.  Stops at the first point that
    does not converge (code 1) or converges unresolved (tail above tol, code 2; its state is
    the row reached); each point that passes gets the residual check between the nodes too.
    Returns (Z, T, iterations, tails, checks, points solved, code) with T the tangents dz/dU
    and the rows of checks (r, u_bottom, u_top) of :func:`theory.compiled._check_one`."""
    K = targets.shape[0]
    n = z1.shape[0]
    n1 = N + 1
    Z = np.empty((K, n))
    T = np.full((K, n), np.nan)
    iters = np.zeros(K, dtype=np.int64)
    res = np.full(K, np.nan)
    chk = np.full((K, 3), np.nan)
    a0 = z0.copy()
    b0 = t0.copy()
    a1 = z1.copy()
    b1 = t1.copy()
    LU, piv, R, dz, work = _workspace(n, n1)
    nu = np.empty(n1)
    e = np.zeros(n)
    e[2 * N + 2] = 1.0  # dR/dU = -e on the velocity row, so dz/dU = J^(-1) e
    for k in range(K):
        z = Z[k]
        U = targets[k]
        if k == 0 and use_guess:
            for j in range(n):
                z[j] = guess[j]
        else:
            _predict(z, v0, a0, b0, v1, a1, b1, two, U, c[18], N)
        conv, it = _point_newton(z, U, N, P, PD, W, c, kinds, wc, closure, tol, max_iter, full_step, contraction,
                                 stop, chord_below, flux_floor, LU, piv, R, dz, work)
        iters[k] = it
        if not conv:
            return Z, T, iters, res, chk, k, 1
        _lu_solve(LU, piv, e, T[k])
        res[k] = _resolution_one(z, N, U, Tt, c[0], flux_floor, nu)
        if not (res[k] <= tol):
            return Z, T, iters, res, chk, k, 2
        if not _check_one(z, U, N, E2, W, c, kinds, wc, closure, flux_floor, chk[k]):
            chk[k, 0] = np.inf
        for j in range(n):
            a0[j], b0[j], a1[j], b1[j] = a1[j], b1[j], z[j], T[k, j]
        v0, v1, two = v1, U, True
    return Z, T, iters, res, chk, K, 0
