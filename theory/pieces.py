"""Piecewise Chebyshev collocation across a kink of g0 (the errata's blend at nu = 0.4).

The blended g0 is only once continuously differentiable at nu = 0.4, so a profile that crosses
it has a jump in a higher derivative there and one Chebyshev series over the whole gap
converges only algebraically.  Here the gap is split at the points where nu crosses the kink:
K pieces, each mapped to [0, 1] and carrying its own Chebyshev interpolants of w = ln(nu_s - nu)
and Q on N + 1 Lobatto nodes, joined by continuity of w and Q.  The interfaces are unknowns
(they move with the solution), fixed by one more condition each: nu = kink there.  On each
piece the profile is smooth, so the coefficients decay geometrically again.

State ``z = [w_0, Q_0, ..., w_{K-1}, Q_{K-1}, b_1 .. b_{K-1}, s, delta]`` with the interfaces
``b_j`` in xi = y/delta.  Rows: 2N collocation rows per piece (rectangular collocation, as in
:mod:`theory.collocation`), three per interface, and the four boundary and integral
conditions of the single-interval problem with the integrals summed over the pieces.
"""

from __future__ import annotations

import math
import time

import numpy as np

from theory import chebyshev as cheb
from theory.collocation import _SIGNS, FLUX_FLOOR, _nodes_needed, to_nu
from theory.problem import Problem, _flux_and_slip
from theory.solution import Solution, _build_solution

PIECE_NODES_MIN = 12     # Lobatto intervals per piece at the start
PIECE_MAX_ITER = 30      # Newton iterations per resolution level
PIECE_DAMPING_MIN = 1.0 / 256


def crossings(problem: Problem, z: np.ndarray, N: int, kink: float) -> list[float]:
    """The points xi in (0, 1) where the single-interval interpolant of nu crosses ``kink``."""
    import scipy.optimize
    nu = to_nu(problem, z[:N + 1])
    xs = np.linspace(0.0, 1.0, 8 * N + 1)
    vals = cheb.interpolate(nu, xs) - kink
    out = []
    for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0):
        f = lambda t: float(cheb.interpolate(nu, np.array([t]))[0]) - kink  # noqa: E731
        out.append(scipy.optimize.brentq(f, xs[i], xs[i + 1], xtol=1e-15))
    return out


def split(problem: Problem, z: np.ndarray, N: int, breaks, Np: int) -> np.ndarray:
    """A piecewise state on Np intervals per piece, interpolated from a single-interval state."""
    xi = cheb.grid(Np)[0]
    edges = np.concatenate(([0.0], breaks, [1.0]))
    n1 = N + 1
    parts = []
    for a, b in zip(edges[:-1], edges[1:]):
        vals = cheb.interpolate(np.vstack([z[:n1], z[n1:2 * n1]]), a + (b - a) * xi)
        parts += [vals[0], vals[1]]
    return np.concatenate(parts + [np.asarray(breaks, dtype=float), z[-2:]])


def _parts(z, N, K):
    n1 = N + 1
    nb = 2 * K * n1
    WQ = z[:nb].reshape(K, 2, n1)
    edges = np.concatenate(([0.0], z[nb:nb + K - 1], [1.0]))
    return WQ, edges, float(z[-2]), float(z[-1])


def residual(problem: Problem, z: np.ndarray, N: int, K: int, w_kink: float, jacobian: bool = True):
    """Residual (and exact Jacobian) of the piecewise collocation system."""
    xi, D, W, P, PD = cheb.grid(N)
    m = problem.model
    n1 = N + 1
    nb = 2 * K * n1
    n = nb + K + 1
    iS, iD = n - 2, n - 1
    WQ, edges, s, delta = _parts(z, N, K)
    L = np.diff(edges)
    w, Q = WQ[:, 0], WQ[:, 1]
    x = np.exp(w)
    nu = m.nu_s - x
    A, A1, B, B1, C, C1 = m.interior(nu, x)
    Ax = A / x
    F = np.stack([Q * Ax, s * s * B - C / s], axis=1)  # (K, 2, n1)
    PF = F @ P.T                                       # (K, 2, N)
    dl = delta * L
    R = np.empty(n)
    R[:2 * K * N] = (WQ @ PD.T + _SIGNS * dl[:, None, None] * PF).reshape(-1)
    r = 2 * K * N
    for j in range(1, K):
        R[r] = w[j - 1, N] - w[j, 0]
        R[r + 1] = Q[j - 1, N] - Q[j, 0]
        R[r + 2] = w[j - 1, N] - w_kink
        r += 3
    iB, iT, iU, iC = r, r + 1, r + 2, r + 3
    (qb, qb_n, qb_s), (ub, ub_n, ub_s) = _flux_and_slip(m, problem.bottom, float(nu[0, 0]), s)
    (qt, qt_n, qt_s), (ut, ut_n, ut_s) = _flux_and_slip(m, problem.top, float(nu[-1, N]), s)
    R[iB] = Q[0, 0] - qb
    R[iT] = Q[-1, N] + qt
    IB = B @ W
    integral = float(L @ IB)
    R[iU] = delta * s * integral + ub + ut - problem.U
    closure = problem.closure
    Inu = nu @ W
    if closure == "bed_bottom":
        R[iC] = w[0, 0] - m._w_bed
    elif closure == "bed_top":
        R[iC] = w[-1, N] - m._w_bed
    else:
        R[iC] = (6.0 / math.pi) * delta * float(L @ Inu) - problem.H
    if not jacobian:
        return R, None
    J = np.zeros((n, n))
    cols = [2 * k * n1 for k in range(K)]
    for k in range(K):
        r0, c0 = 2 * k * N, cols[k]
        J[r0:r0 + N, c0:c0 + n1] = PD - P * (dl[k] * Q[k] * (A1[k] + Ax[k]))
        J[r0:r0 + N, c0 + n1:c0 + 2 * n1] = P * (dl[k] * Ax[k])
        J[r0:r0 + N, iD] = L[k] * PF[k, 0]
        J[r0 + N:r0 + 2 * N, c0:c0 + n1] = P * (dl[k] * (s * s * B1[k] - C1[k] / s) * x[k])
        J[r0 + N:r0 + 2 * N, c0 + n1:c0 + 2 * n1] = PD
        J[r0 + N:r0 + 2 * N, iS] = (-2.0 * dl[k] * s * B[k] - dl[k] / (s * s) * C[k]) @ P.T
        J[r0 + N:r0 + 2 * N, iD] = -L[k] * PF[k, 1]
        # L_k = b_{k+1} - b_k: the rows of piece k against the interfaces
        dL = np.concatenate([delta * PF[k, 0], -delta * PF[k, 1]])
        if k + 1 <= K - 1:
            J[r0:r0 + 2 * N, nb + k] += dL
        if k >= 1:
            J[r0:r0 + 2 * N, nb + k - 1] -= dL
    r = 2 * K * N
    for j in range(1, K):
        J[r, cols[j - 1] + N] = 1.0
        J[r, cols[j]] = -1.0
        J[r + 1, cols[j - 1] + n1 + N] = 1.0
        J[r + 1, cols[j] + n1] = -1.0
        J[r + 2, cols[j - 1] + N] = 1.0
        r += 3
    cl = cols[-1]
    J[iB, n1] = 1.0
    J[iB, 0] = qb_n * x[0, 0]
    J[iB, iS] = -qb_s
    J[iT, cl + n1 + N] = 1.0
    J[iT, cl + N] = -qt_n * x[-1, N]
    J[iT, iS] = qt_s
    for k in range(K):
        J[iU, cols[k]:cols[k] + n1] = (-delta * s * L[k]) * (W * B1[k] * x[k])
    J[iU, 0] -= ub_n * x[0, 0]
    J[iU, cl + N] -= ut_n * x[-1, N]
    J[iU, iS] = delta * integral + ub_s + ut_s
    J[iU, iD] = s * integral
    for j in range(1, K):
        J[iU, nb + j - 1] = delta * s * (IB[j - 1] - IB[j])
    if closure == "bed_bottom":
        J[iC, 0] = 1.0
    elif closure == "bed_top":
        J[iC, cl + N] = 1.0
    else:
        for k in range(K):
            J[iC, cols[k]:cols[k] + n1] = (-(6.0 / math.pi) * delta * L[k]) * (W * x[k])
        J[iC, iD] = (6.0 / math.pi) * float(L @ Inu)
        for j in range(1, K):
            J[iC, nb + j - 1] = (6.0 / math.pi) * delta * (Inu[j - 1] - Inu[j])
    return R, J


def _flux_scale(problem, z, N, K) -> float:
    WQ, _, s, _ = _parts(z, N, K)
    return max(float(np.abs(WQ[:, 1]).max()), FLUX_FLOOR * abs(s) * problem.U, 1e-300)


def _step_norm(problem, z, dz, N, K) -> float:
    n1 = N + 1
    nb = 2 * K * n1
    d = dz[:nb].reshape(K, 2, n1)
    return max(float(np.abs(d[:, 0]).max()), float(np.abs(d[:, 1]).max()) / _flux_scale(problem, z, N, K),
               float(np.abs(dz[nb:nb + K - 1]).max(initial=0.0)), abs(dz[-2] / z[-2]), abs(dz[-1] / z[-1]))


def _max_step(problem, z, dz, N, K) -> float:
    """Largest alpha <= 1 that keeps the interfaces ordered inside (0, 1), nu > 0, s and delta > 0."""
    n1 = N + 1
    nb = 2 * K * n1
    alpha = 1.0
    dw = dz[:nb].reshape(K, 2, n1)[:, 0]
    big = float(np.abs(dw).max())
    if big > 2.0:
        alpha = 2.0 / big
    w = z[:nb].reshape(K, 2, n1)[:, 0]
    up = dw > 0
    if up.any():
        alpha = min(alpha, 0.9 * float(((problem.model._w_empty - w[up]) / dw[up]).min()))
    edges = np.concatenate(([0.0], z[nb:nb + K - 1], [1.0]))
    dedges = np.concatenate(([0.0], dz[nb:nb + K - 1], [0.0]))
    dL, L = np.diff(dedges), np.diff(edges)
    shrink = dL < 0
    if shrink.any():
        alpha = min(alpha, 0.9 * float((L[shrink] / -dL[shrink]).min()))
    for k in (-2, -1):
        if dz[k] < 0:
            alpha = min(alpha, 0.9 * z[k] / -dz[k])
    return alpha


def newton(problem, z, N, K, w_kink, tol, max_iter=PIECE_MAX_ITER):
    """Damped Newton (a fresh Jacobian each step; a step is accepted when the simplified Newton
    correction shrinks).  Returns (z, status, iterations)."""
    import scipy.optimize
    prev = math.inf
    for it in range(1, max_iter + 1):
        R, J = residual(problem, z, N, K, w_kink)
        if not np.isfinite(R).all() or not np.isfinite(J).all():
            return z, "out_of_domain", it
        try:
            lu = scipy.linalg.lu_factor(J, check_finite=False)
        except (ValueError, np.linalg.LinAlgError):
            return z, "singular", it
        dz = -scipy.linalg.lu_solve(lu, R, check_finite=False)
        norm = _step_norm(problem, z, dz, N, K)
        if not math.isfinite(norm):
            return z, "singular", it
        alpha = min(1.0, _max_step(problem, z, dz, N, K))
        if alpha == 1.0 and norm < 1e-3:
            z = z + dz
            theta = norm / prev
            if norm < tol or (0 < theta < 0.2 and theta * norm / (1 - theta) < 0.1 * tol):
                return z, "converged", it
            prev = norm
            continue
        while True:
            if alpha < PIECE_DAMPING_MIN:
                return z, "max_iterations", it
            trial = z + alpha * dz
            with np.errstate(all="ignore"):
                Rt, _ = residual(problem, trial, N, K, w_kink, jacobian=False)
            if np.isfinite(Rt).all():
                dbar = scipy.linalg.lu_solve(lu, Rt, check_finite=False)
                if _step_norm(problem, z, dbar, N, K) <= (1.0 - alpha / 4.0) * norm:
                    break
            alpha /= 2.0
        z, prev = trial, math.inf
    return z, "max_iterations", max_iter


def tails(problem, z, N, K) -> np.ndarray:
    """The resolution gauge of each piece: its last three Chebyshev coefficients of nu relative
    to its mean nu, and of Q relative to the flux scale of the whole profile."""
    WQ, _, _, _ = _parts(z, N, K)
    T = cheb.tail_matrix(N)
    nu = problem.model.nu_s - np.exp(WQ[:, 0])
    qs = _flux_scale(problem, z, N, K)
    return np.maximum(np.abs(nu @ T.T).max(axis=1) / nu.mean(axis=1), np.abs(WQ[:, 1] @ T.T).max(axis=1) / qs)


def resample(z, N, K, N_new) -> np.ndarray:
    WQ, edges, _, _ = _parts(z, N, K)
    xi = cheb.grid(N_new)[0]
    parts = [cheb.interpolate(WQ[k], xi) for k in range(K)]
    return np.concatenate([np.concatenate([p[0], p[1]]) for p in parts] + [edges[1:-1], z[-2:]])


def residual_check(problem, z, N, K, w_kink) -> float:
    """The ODE residuals between the nodes of every piece (a uniform grid of cell centres), each
    scaled by the size of its terms, and the algebraic conditions (continuity, the kink, the
    boundaries and integrals) scaled by their own sizes."""
    m = problem.model
    WQ, edges, s, delta = _parts(z, N, K)
    L = np.diff(edges)
    _, E2 = cheb.check_grid_stacked(N)
    Mt = E2.shape[0] // 2
    V = WQ @ E2.T
    w_t, dw_t, Q_t, dQ_t = V[:, 0, :Mt], V[:, 0, Mt:], V[:, 1, :Mt], V[:, 1, Mt:]
    x_t = np.exp(w_t)
    nu_t = m.nu_s - x_t
    if (nu_t <= 0).any():
        return math.inf
    A, B, C = m.interior_values(nu_t, x_t)
    qs = _flux_scale(problem, z, N, K)
    Ax = A / x_t
    dl = (delta * L)[:, None]
    r1 = float((np.abs(dw_t + dl * Q_t * Ax) / (dl * Ax.max(axis=1, keepdims=True) * qs)).max())
    prod, diss = dl * s * s * B, dl / s * C
    r2 = float((np.abs(dQ_t - (prod - diss)) / (prod + diss).max(axis=1, keepdims=True)).max())
    R, _ = residual(problem, z, N, K, w_kink, jacobian=False)
    tail = R[2 * K * N:]
    scale = np.ones_like(tail)
    for j in range(K - 1):
        scale[3 * j + 1] = qs
    scale[-4:-2] = qs
    scale[-2] = max(problem.U, 1e-300)
    scale[-1] = problem.H if problem.closure == "holdup" else 1.0
    r = max(r1, r2, float((np.abs(tail) / scale).max(initial=0.0)))
    return r if math.isfinite(r) else math.inf


def solve(problem: Problem, case: str, params: dict, z1: np.ndarray, N1: int, tol: float, kink: float,
          max_nodes: int, t0: float, iters0: int, lu1, check_limit: float) -> Solution | None:
    """The piecewise solve started from a single-interval solution (z1 on N1 intervals) whose
    profile crosses ``kink``; None where it does not apply or does not converge (the caller
    then keeps the single-interval result)."""
    breaks = crossings(problem, z1, N1, kink)
    if not breaks:
        return None
    K = len(breaks) + 1
    N = max(PIECE_NODES_MIN, int(math.ceil(N1 / K)))
    cap = max(N, max_nodes // K)
    z = split(problem, z1, N1, breaks, N)
    w_kink = math.log(problem.model.nu_s - kink)
    total = iters0
    while True:
        z, status, it = newton(problem, z, N, K, w_kink, tol)
        total += it
        if status != "converged":
            return None
        res = tails(problem, z, N, K)
        if res.max() <= tol:
            break
        if N >= cap:
            return None
        WQ, _, s, delta = _parts(z, N, K)
        need = max(_nodes_needed(problem, np.concatenate([WQ[k, 0], WQ[k, 1], [s, delta]]), N, tol)
                   for k in range(K))
        N_new = min(cap, max(N + 4, min(need, 2 * N)))
        z, N = resample(z, N, K, N_new), N_new
    check = residual_check(problem, z, N, K, w_kink)
    status = "converged" if check <= check_limit else "residual"
    WQ, edges, s, delta = _parts(z, N, K)
    sol = _build_solution(problem, case, params, z1, N1, status, total, t0, float(res.max()), lu=lu1,
                          message=None if status == "converged" else
                          f"Newton converged but the independent residual check between the nodes failed. "
                          f"Residual {check:.1e} > {check_limit:.0e}.")
    xi = cheb.grid(N)[0]
    L = np.diff(edges)
    sol.y = np.concatenate([delta * (a + l * xi) for a, l in zip(edges[:-1], L)])
    sol._xn = np.exp(WQ[:, 0]).reshape(-1)
    sol.nu = problem.model.nu_s - sol._xn
    sol.Q = WQ[:, 1].reshape(-1).copy()
    sol.nodes = K * (N + 1)
    sol.breaks = tuple(float(delta * b) for b in edges[1:-1])
    sol.piece_tails = tuple(float(t) for t in res)
    sol.stress_ratio, sol.thickness = s, delta
    sol.slip_bottom = float(_flux_and_slip(problem.model, problem.bottom, float(sol.nu[0]), s)[1][0])
    sol.slip_top = float(_flux_and_slip(problem.model, problem.top, float(sol.nu[-1]), s)[1][0])
    sol.residual = check
    sol.solve_time = time.perf_counter() - t0
    return sol
