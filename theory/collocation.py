"""Chebyshev collocation of the problem on one interval: the residual and its exact Jacobian
(for one state or a stack of states differing only in U), the cold start, resampling, the
coefficient-tail gauge of resolution and the independent residual check between the nodes.

The state is z = [w, Q, s, delta] on N + 1 Lobatto nodes, w = ln(nu_s - nu)."""

from __future__ import annotations

import functools
import math

import numpy as np

from theory import chebyshev as cheb
from theory import compiled
from theory.problem import Problem, _flux_and_slip, _homogeneous

REFINE_FACTOR = 1.5       # growth of N when the coefficients have not decayed


def _unpack(z, N):
    """(w, Q, s, delta) of a state vector; the first block is w = ln(nu_s - nu)."""
    n1 = N + 1
    return z[:n1], z[n1:2 * n1], z[2 * n1], z[2 * n1 + 1]


def to_nu(problem: Problem, w):
    """Volume fraction from the unknown w = ln(nu_s - nu)."""
    return problem.model.nu_s - np.exp(w)


def to_w(problem: Problem, nu):
    return np.log(problem.model.nu_s - np.asarray(nu, dtype=float))


def residual(problem: Problem, z: np.ndarray, N: int, jacobian: bool = True, U=None):
    """Residual (and Jacobian) of the collocation system for z = [w, Q, s, delta].

    The volume fraction is carried as ``w = ln(nu_s - nu)``: every coefficient behaves like a
    power of ``nu_s - nu`` near jamming, so in w the problem stays smooth and Newton's linear
    model good even when nu is within 1e-9 of nu_s, and nu < nu_s holds by construction.
    ``dw/dxi = -(dnu/dxi)/(nu_s - nu) = -delta Q A/x`` with ``x = nu_s - nu``.

    ``z`` may also be a stack of states, shape (B, n), of B problems that differ only in the
    velocity ``U`` (an array of B values): the residuals and Jacobians are then stacked too.
    The compiled path (:mod:`theory.compiled`) evaluates it where it applies.
    """
    fast = _compiled_residual(problem, z, N, jacobian, U)
    if fast is not None:
        return fast
    xi, D, W, P, PD = cheb.grid(N)
    m = problem.model
    n1 = N + 1
    batch = z.ndim == 2
    w, Q = z[..., :n1], z[..., n1:2 * n1]
    if batch:
        s, delta = z[:, 2 * n1], z[:, 2 * n1 + 1]
        sc, dc = s[:, None], delta[:, None]  # as columns against the node axis
        U = problem.U if U is None else U
    else:
        s, delta = float(z[2 * n1]), float(z[2 * n1 + 1])
        sc, dc, U = s, delta, problem.U
    x = np.exp(w)
    nu = m.nu_s - x
    if jacobian:
        A, A1, B, B1, C, C1 = m.interior(nu, x)
    else:
        A, B, C = m.interior_values(nu, x)
    Ax = A / x
    F = np.empty(z.shape[:-1] + (2, n1))
    F[..., 0, :] = Q * Ax                        # -dw/dxi / delta
    F[..., 1, :] = (sc * sc) * B - C * (1.0 / sc)  # dQ/dxi / delta
    PF = F @ P.T                                 # both right-hand sides resampled at once
    R = np.empty(z.shape)
    sign = _SIGNS * (dc[..., None] if batch else delta)
    R[..., :2 * N] = (z[..., :2 * n1].reshape(z.shape[:-1] + (2, n1)) @ PD.T + sign * PF).reshape(
        z.shape[:-1] + (2 * N,))
    # boundary rows: flux at each end.  Q(0) = Q_in(bottom); Q(delta) = -Q_in(top)
    nub, nut = (nu[:, 0], nu[:, N]) if batch else (float(nu[0]), float(nu[N]))
    ((qb, qb_n, qb_s), (ub, ub_n, ub_s)), ((qt, qt_n, qt_s), (ut, ut_n, ut_s)) = _both_walls(problem, nub, nut, s)
    iB, iT, iU, iC = 2 * N, 2 * N + 1, 2 * N + 2, 2 * N + 3
    R[..., iB] = Q[..., 0] - qb
    R[..., iT] = Q[..., N] + qt
    integral = B @ W if batch else float(W @ B)
    R[..., iU] = delta * s * integral + ub + ut - U
    closure = problem.closure
    if closure == "bed_bottom":
        R[..., iC] = w[..., 0] - m._w_bed
    elif closure == "bed_top":
        R[..., iC] = w[..., N] - m._w_bed
    else:
        holdup = nu @ W if batch else float(W @ nu)
        R[..., iC] = (6.0 / math.pi) * delta * holdup - problem.H
    if not jacobian:
        return R, None
    n = 2 * n1 + 2
    Jm = np.zeros(z.shape[:-1] + (n, n))
    # d/dw, d/dQ, d/ds, d/ddelta of the collocated ODE for w (dnu/dw = -x)
    Jm[..., :N, :n1] = PD - P * (dc * (Q * (A1 + Ax)))[..., None, :]
    Jm[..., :N, n1:2 * n1] = P * (dc * Ax)[..., None, :]
    Jm[..., :N, 2 * n1 + 1] = PF[..., 0, :]
    # ... and for Q
    Jm[..., N:2 * N, :n1] = P * (dc * ((sc * sc) * B1 - C1 * (1.0 / sc)) * x)[..., None, :]
    Jm[..., N:2 * N, n1:2 * n1] = PD
    Jm[..., N:2 * N, 2 * n1] = ((-2.0 * dc * sc) * B - (dc / (sc * sc)) * C) @ P.T
    Jm[..., N:2 * N, 2 * n1 + 1] = -PF[..., 1, :]
    # boundary rows
    Jm[..., iB, n1] = 1.0
    Jm[..., iB, 0] = qb_n * x[..., 0]
    Jm[..., iB, 2 * n1] = -qb_s
    Jm[..., iT, 2 * n1 - 1] = 1.0
    Jm[..., iT, N] = -qt_n * x[..., N]
    Jm[..., iT, 2 * n1] = qt_s
    Jm[..., iU, :n1] = (-dc * sc) * (W * B1 * x)
    Jm[..., iU, 0] -= ub_n * x[..., 0]
    Jm[..., iU, N] -= ut_n * x[..., N]
    Jm[..., iU, 2 * n1] = delta * integral + ub_s + ut_s
    Jm[..., iU, 2 * n1 + 1] = s * integral
    if closure == "bed_bottom":
        Jm[..., iC, 0] = 1.0
    elif closure == "bed_top":
        Jm[..., iC, N] = 1.0
    else:
        Jm[..., iC, :n1] = (-(6.0 / math.pi) * dc) * (W * x)
        Jm[..., iC, 2 * n1 + 1] = (6.0 / math.pi) * holdup
    return R, Jm


def _c(a):
    """A C-contiguous float array (the one layout the kernels are compiled for)."""
    return np.ascontiguousarray(a, dtype=float)


def _each(U, B: int) -> np.ndarray:
    """The velocities of B stacked states: U itself where it is one per state, else U B times."""
    if isinstance(U, np.ndarray) and U.shape == (B,):
        return _c(U)
    return np.full(B, float(np.asarray(U).reshape(-1)[0]) if np.ndim(U) else float(U))


def _compiled_operands(problem: Problem, N: int):
    """(N, P, PD, W, constants, wall kinds, wall constants, closure): what the compiled kernels
    of the collocation system take of problem on N intervals (:func:`theory.compiled.setup`
    and the grid), or None where the compiled path does not apply."""
    args = compiled.setup(problem)
    if args is None:
        return None
    _, _, W, P, PD = cheb.grid(N)
    return (N, P, PD, W, *args)


def _compiled_residual(problem: Problem, z, N, jacobian, U):
    """:func:`residual` by the compiled kernel, or None where it does not apply."""
    operands = _compiled_operands(problem, N)
    if operands is None:
        return None
    Z = _c(z if z.ndim == 2 else z[None, :])
    Uv = _each(problem.U if U is None or z.ndim == 1 else U, Z.shape[0])
    R, J, ok = compiled.kernels().stack_residual(Z, Uv, *operands, jacobian)
    if not ok:
        return None
    if z.ndim == 1:
        return R[0], (J[0] if jacobian else None)
    return R, (J if jacobian else None)


def _both_walls(problem: Problem, nub, nut, s):
    """The flux and slip triples of :func:`theory.problem._flux_and_slip` at the bottom and at
    the top; for a stack of states with the same kind of wall at both ends, in one evaluation."""
    m = problem.model
    if isinstance(nub, np.ndarray) and problem.bottom == problem.top:
        B = len(nub)
        both = _flux_and_slip(m, problem.bottom, np.concatenate((nub, nut)), np.concatenate((s, s)))
        halves = [[(v[:B], v[B:]) if isinstance(v, np.ndarray) else (v, v) for v in triple] for triple in both]
        return tuple(tuple(tuple(h[k] for h in triple) for triple in halves) for k in (0, 1))
    return _flux_and_slip(m, problem.bottom, nub, s), _flux_and_slip(m, problem.top, nut, s)


_SIGNS = np.array([[1.0], [-1.0]])  # +delta on the w rows, -delta on the Q rows


FLUX_FLOOR = 1e-3  # fluxes are measured against max(|Q|, FLUX_FLOOR * s U), the work of the stress


def _flux_scales(Z: np.ndarray, N: int, U) -> np.ndarray:
    """The flux scale of each of a stack of states Z (B, n) at velocities U."""
    return np.maximum(np.maximum(np.abs(Z[:, N + 1:2 * N + 2]).max(axis=1), FLUX_FLOOR * np.abs(Z[:, 2 * N + 2]) * U),
                      1e-300)


def _flux_scale(problem: Problem, z, N) -> float:
    return float(_flux_scales(z[None, :], N, problem.U)[0])


GUESS_GRID = 48  # values of nu_s - nu (geometric, from nu_s - 0.3 to 1e-9 nu_s) the cold start scans


@functools.lru_cache(maxsize=16)
def _guess_grid(nu_s: float) -> np.ndarray:
    """The values of nu_s - nu that :func:`_holdup_fraction` scans (read-only)."""
    x = np.geomspace(nu_s - 0.3, nu_s * 1e-9, GUESS_GRID)
    x.setflags(write=False)
    return x


def _holdup_fraction(problem: Problem) -> float:
    """The uniform nu of homogeneous shear with the problem's hold-up and velocity (both walls'
    slips included): the root of the velocity mismatch, bracketed on a geometric grid of
    nu_s - nu in one vectorised evaluation and placed by linear interpolation in ln(nu_s - nu);
    nu_s (1 - 1e-6) where there is no sign change.  A starting guess only."""
    m = problem.model
    x = _guess_grid(m.nu_s)
    nu = m.nu_s - x
    same = problem.bottom == problem.top  # one evaluation for both walls
    with np.errstate(all="ignore"):
        s, rate = m.simple_shear(nu, x)
        slip = sum(np.broadcast_to(_flux_and_slip(m, b, nu, s)[1][0], nu.shape)
                   for b in ((problem.bottom,) if same else (problem.bottom, problem.top)))
        if same:
            slip = 2.0 * slip
        mis = problem.U - slip - rate * math.pi * problem.H / (6.0 * nu)
    cap = m.nu_s * (1 - 1e-6)
    if not (np.isfinite(mis[0]) and np.isfinite(mis[-1])) or mis[0] * mis[-1] >= 0:
        return cap
    k = int(np.flatnonzero(np.sign(mis[1:]) != np.sign(mis[:-1]))[0])
    lx0, lx1 = math.log(x[k]), math.log(x[k + 1])
    f0, f1 = float(mis[k]), float(mis[k + 1])
    lx = lx0 + (lx1 - lx0) * f0 / (f0 - f1) if f0 != f1 else lx0
    return min(m.nu_s - math.exp(lx), cap)


def cold_guess(problem: Problem, N: int) -> np.ndarray:
    """A uniform-shear starting point: nu uniform, s and shear rate of simple shear at that nu."""
    m = problem.model
    xi = cheb.grid(N)[0]

    def slips(nu, s):
        return sum(float(_flux_and_slip(m, b, nu, s)[1][0]) for b in (problem.bottom, problem.top))

    if problem.closure == "holdup":
        nu0 = _holdup_fraction(problem)
        s0, rate = _homogeneous(m, nu0)
        delta0 = math.pi * problem.H / (6.0 * nu0)
    else:
        nu0 = m.nu_bed
        s0, rate = _homogeneous(m, nu0)
        delta0 = max((problem.U - slips(nu0, s0)) / rate, 0.5)
    qb = _flux_and_slip(m, problem.bottom, nu0, s0)[0][0]
    qt = -_flux_and_slip(m, problem.top, nu0, s0)[0][0]
    Q0 = qb + (qt - qb) * xi
    return np.concatenate([np.full(N + 1, math.log(m.nu_s - nu0)), Q0, [s0, delta0]])


def resample(z: np.ndarray, N_old: int, N_new: int) -> np.ndarray:
    """Move a state vector to another number of nodes by Chebyshev interpolation."""
    if N_old == N_new:
        return z.copy()
    w, Q, s, delta = _unpack(z, N_old)
    vals = np.vstack([w, Q]) @ cheb.resampling_matrix(N_old, N_new).T
    return np.concatenate([vals[0], vals[1], [s, delta]])


def resample_stack(Z: np.ndarray, N_old: int, N_new: int) -> np.ndarray:
    """:func:`resample` of each row of a stack of state vectors."""
    B = Z.shape[0]
    out = np.empty((B, 2 * N_new + 4))
    n1 = N_old + 1
    out[:, :2 * N_new + 2] = (Z[:, :2 * n1].reshape(B, 2, n1) @ cheb.resampling_matrix(N_old, N_new).T).reshape(B, -1)
    out[:, -2:] = Z[:, -2:]
    return out


def residual_check(problem: Problem, z: np.ndarray, N: int) -> float:
    """Independent check of a solution between the collocation nodes.

    The interpolants of w = ln(nu_s - nu) and Q and their derivatives are evaluated on a uniform
    grid of cell centres that avoids every node, where the ODEs were never imposed; each ODE
    residual is scaled by the size of its terms, each boundary residual by its own terms.
    """
    return _residual_check(problem, z, N)[0]


def _residual_check(problem: Problem, z: np.ndarray, N: int):
    """:func:`residual_check` and the two slip velocities it evaluates on the way."""
    r, ub, ut = _check_batch(problem, z[None, :], N, np.array([problem.U]))
    return float(r[0]), float(ub[0]), float(ut[0])


def _check_batch(problem: Problem, Z: np.ndarray, N: int, U: np.ndarray):
    """The residual check (and slips) of B states Z (B, n) of problems differing only in U."""
    args = compiled.setup(problem)
    if args is not None:
        r, ub, ut, ok = compiled.kernels().check_batch(_c(Z), _each(U, Z.shape[0]), N,
                                                       cheb.check_grid_stacked(N)[1], cheb.grid(N)[2], *args,
                                                       FLUX_FLOOR)
        if ok:
            return r, ub, ut
    m = problem.model
    n1 = N + 1
    Q = Z[:, n1:2 * n1]
    s, delta = Z[:, 2 * n1], Z[:, 2 * n1 + 1]
    _, E2 = cheb.check_grid_stacked(N)
    Mt = E2.shape[0] // 2
    V = Z[:, :2 * n1].reshape(-1, 2, n1) @ E2.T  # [w, Q] and their derivatives at the check points
    w_t, dw_t, Q_t, dQ_t = V[:, 0, :Mt], V[:, 0, Mt:], V[:, 1, :Mt], V[:, 1, Mt:]
    x_all = np.exp(np.concatenate((w_t, Z[:, :n1]), axis=1))  # check points, then the nodes
    nu_all = m.nu_s - x_all
    bad = (nu_all <= 0).any(axis=1)
    if bad.any():
        nu_all = np.where(bad[:, None], 0.5 * m.nu_s, nu_all)  # placeholders; reported as inf
        x_all = np.where(bad[:, None], 0.5 * m.nu_s, x_all)
    A_all, B_all, C_all = m.interior_values(nu_all, x_all)
    A, B, C, x_t = A_all[:, :Mt], B_all[:, :Mt], C_all[:, :Mt], x_all[:, :Mt]
    qs = _flux_scales(Z, N, U)
    Ax = A / x_t
    dl, sl = delta[:, None], s[:, None]
    r1 = np.abs(dw_t + dl * Q_t * Ax).max(axis=1) / np.maximum(delta * Ax.max(axis=1) * qs, 1e-300)
    prod, diss = (dl * sl * sl) * B, (dl / sl) * C
    r2 = np.abs(dQ_t - (prod - diss)).max(axis=1) / (prod + diss).max(axis=1)
    nu = nu_all[:, Mt:]
    ((qb, _, _), (ub, _, _)), ((qt, _, _), (ut, _, _)) = _both_walls(problem, nu[:, 0], nu[:, -1], s)
    W = cheb.grid(N)[2]
    u_int = delta * s * (B_all[:, Mt:] @ W)
    r = np.maximum(r1, r2)
    r = np.maximum(r, np.abs(Q[:, 0] - qb) / qs)
    r = np.maximum(r, np.abs(Q[:, -1] + qt) / qs)
    r = np.maximum(r, np.abs(u_int + ub + ut - U) / np.maximum(U, 1e-300))
    if problem.closure == "holdup":
        r = np.maximum(r, np.abs((6 / math.pi) * delta * (nu @ W) - problem.H) / problem.H)
    else:
        i = 0 if problem.closure == "bed_bottom" else -1
        r = np.maximum(r, np.abs(nu[:, i] - m.nu_bed) / m.nu_bed)
    r = np.where(bad | ~np.isfinite(r), np.inf, r)
    return r, np.broadcast_to(ub, r.shape), np.broadcast_to(ut, r.shape)


def _resolution(problem, z, N) -> float:
    """Last Chebyshev coefficients of nu relative to nu, and of Q relative to the flux scale."""
    return float(_resolution_batch(problem, z[None, :], N, problem.U)[0])


def _resolution_batch(problem: Problem, Z: np.ndarray, N: int, U) -> np.ndarray:
    """:func:`_resolution` of each of a stack of states: the largest of the last three Chebyshev
    coefficients of nu relative to its mean, and of Q relative to the flux scale."""
    T = cheb.tail_matrix(N)
    if compiled.setup(problem) is not None:
        return compiled.kernels().resolution_batch(_c(Z), _each(U, Z.shape[0]), N, T,
                                                   problem.model.nu_s, FLUX_FLOOR)
    n1 = N + 1
    nu = problem.model.nu_s - np.exp(Z[:, :n1])
    Q = Z[:, n1:2 * n1]
    qs = _flux_scales(Z, N, U)
    return np.maximum(np.abs(nu @ T.T).max(axis=1) / nu.mean(axis=1), np.abs(Q @ T.T).max(axis=1) / qs)


def _nodes_needed(problem, z, N, tol) -> int:
    """N at which the coefficients should reach tol, from their geometric decay rate."""
    w, Q, _, _ = _unpack(z, N)
    nu = to_nu(problem, w)
    if compiled.setup(problem) is not None:  # the fit compiled, the coefficients as below
        return compiled.kernels().nodes_needed(cheb.coefficients(nu), cheb.coefficients(Q), nu, z, N, float(problem.U),
                                               tol, FLUX_FLOOR, REFINE_FACTOR)
    need = N
    for v, scale in ((nu, float(np.mean(nu))), (Q, _flux_scale(problem, z, N))):
        c = np.abs(cheb.coefficients(v))
        k = np.arange(N // 2, N + 1)
        logc = np.log(np.maximum(c[k] / scale, 1e-300))
        if logc.max() <= math.log(tol):
            continue
        kc = k - k.mean()  # least-squares line through (k, logc)
        slope = float(kc @ logc) / float(kc @ kc)
        intercept = float(logc.mean()) - slope * float(k.mean())
        if slope < -0.05:  # geometric decay: extrapolate the fitted line down to tol
            need = max(need, int(math.ceil((intercept - math.log(tol)) / -slope)) + 2)
        else:
            need = max(need, int(math.ceil(N * REFINE_FACTOR)))
    return need
