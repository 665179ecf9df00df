"""Steady plane shear at fixed pressure between erodible and/or bumpy boundaries.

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
step where Newton fails; a sweep along U continues only through anchors and solves the points
between them together, one Newton iteration on the stacked systems (:func:`sweep`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.linalg
import scipy.optimize

from . import chebyshev as cheb
from .errors import ParameterError
from .model import Model
from .scene import CASES, Scene


#: What each status means (the habit of scipy's solve_bvp TERMINATION_MESSAGES).
TERMINATION_MESSAGES = {
    "converged": "Newton converged, the Chebyshev coefficients decayed to the tolerance and the "
                 "independent residual check passed.",
    "max_iterations": "The maximum number of Newton iterations was reached without convergence.",
    "singular": "The Newton matrix is singular.",
    "out_of_domain": "The iteration left the physical domain 0 < nu < nu_s, s > 0, delta > 0.",
    "resolution": "The maximum number of collocation nodes was reached before the Chebyshev "
                  "coefficients decayed to the tolerance.",
    "residual": "Newton converged but the independent residual check between the nodes failed.",
    "no_solution": "No steady solution exists for these parameters.",
}

#: Bands thinner than this (in d) are flagged: the continuum theory assumes many particles across.
THIN_BAND_THICKNESS = 1.0

REGIME_MESSAGES = {
    "continuum": "",
    "thin_band": "The band is thinner than THIN_BAND_THICKNESS = {limit:g} d (delta = {delta:.3g} d): the continuum "
                 "assumption of the theory (fields that vary slowly on the scale of a particle) fails here, so "
                 "these numbers solve the equations but do not describe a flow.",
}

# Tuning constants of the solver, in one place.
NODES_INITIAL = 16        # Lobatto intervals for a cold start
NODES_MAX = 384           # give up refining beyond this (status "resolution")
NODES_ACROSS_KINK = 160   # ... or beyond this where nu crosses a kink of g0 (algebraic convergence)
REFINE_FACTOR = 1.5       # growth of N when the coefficients have not decayed
MAX_ITER = 40             # Newton iterations per resolution level
DAMPING_MIN = 1.0 / 1024  # smallest damping factor before declaring failure
FULL_STEP_BELOW = 1e-3    # scaled Newton steps this small are taken without a damping test
CHORD_CONTRACTION = 0.2   # chord steps (reused Jacobian) go on while each is 5x smaller than the last
STOP_FACTOR = 0.1         # ... and stop once the error they leave is estimated below 0.1 tol
ROUNDOFF_STEP = 1e-6      # profile steps below this that no longer shrink are taken as roundoff
FRACTION_TO_BOUNDARY = 0.9  # a damped step stops this fraction of the way to nu = 0, s = 0 or delta = 0
RESIDUAL_FACTOR = 1e3     # residual check passes below RESIDUAL_FACTOR * tol ...
RESIDUAL_FLOOR = 1e-9     # ... or below this floor, whichever is larger
CONTINUATION_HALVINGS = 5  # a failed continuation step is split at most 2^5 times


@dataclass(frozen=True)
class Boundary:
    """A boundary: ``erodible``, ``bumpy`` (with bumpiness psi) or ``adiabatic``.

    ``adiabatic`` (no slip, no energy flux) is not in the paper; it makes homogeneous simple
    shear a boundary-value problem, which the tests use.

    A bumpy boundary may carry imposed values in place of the paper's conditions (the hybrid
    solve): ``slip``, the speed of the flow relative to the wall at the wall (>= 0, in
    (p/rho)^(1/2)), in place of Eq. 11; ``flux``, the flux of fluctuation energy *into* the flow
    through the wall (positive: the wall is a source, as Q_B of Eq. 12; in p (p/rho)^(1/2)), in
    place of Eq. 12.
    """

    kind: str
    psi: float | None = None
    slip: float | None = None
    flux: float | None = None

    def __post_init__(self):
        if self.kind not in ("erodible", "bumpy", "adiabatic"):
            raise ParameterError("boundary", self.kind, "must be erodible, bumpy or adiabatic")
        if (self.kind == "bumpy") != (self.psi is not None):
            raise ParameterError("psi", self.psi, "a bumpy boundary needs psi, the others none")
        if self.kind != "bumpy" and (self.slip is not None or self.flux is not None):
            raise ParameterError("wall_slip" if self.slip is not None else "wall_flux", None,
                                 "only a bumpy wall takes an imposed slip or energy flux")
        if self.slip is not None and not (math.isfinite(self.slip) and self.slip >= 0):
            raise ParameterError("wall_slip", self.slip, "must be a finite number >= 0 (speed relative to the wall)")
        if self.flux is not None and not math.isfinite(self.flux):
            raise ParameterError("wall_flux", self.flux, "must be a finite number (energy flux into the flow)")

    @property
    def conditions(self) -> dict:
        """Which condition fixes the slip and the energy flux at this boundary."""
        if self.kind == "erodible":
            return {"kind": "erodible", "slip": "none (u = 0 at the bed)", "energy_flux": "Eq. 10"}
        if self.kind == "adiabatic":
            return {"kind": "adiabatic", "slip": "none", "energy_flux": "none"}
        return {"kind": "bumpy",
                "slip": "Eq. 11" if self.slip is None else f"imposed {self.slip:.10g}",
                "energy_flux": "Eq. 12" if self.flux is None else f"imposed {self.flux:.10g}"}


@dataclass(frozen=True)
class Problem:
    """A boundary-value problem: model, boundaries at y = 0 and y = delta, U and maybe H."""

    model: Model
    bottom: Boundary
    top: Boundary
    U: float
    H: float | None = None

    @property
    def closure(self) -> str:
        """Which condition fixes the level of nu: the bed fraction, or the hold-up H."""
        if self.bottom.kind == "erodible":
            return "bed_bottom"
        if self.top.kind == "erodible":
            return "bed_top"
        return "holdup"

    def __post_init__(self):
        if self.closure == "holdup" and (self.H is None or self.H <= 0):
            raise ParameterError("H", self.H, "must be > 0 when neither boundary is erodible")
        if self.closure != "holdup" and self.H is not None:
            raise ParameterError("H", self.H, "not used when a boundary is erodible")


def _wall_values(case: str, name: str, value) -> tuple:
    """(bottom, top) of an imposed wall value given as one number or a (bottom, top) pair."""
    if value is None:
        return None, None
    vals = [value] if np.ndim(value) == 0 else list(value)
    try:
        vals = [float(v) for v in vals]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number or a (bottom, top) pair of numbers") from None
    if case == "EE":
        raise ParameterError(name, value, "EE has no bumpy wall (give it for BE or BB)")
    if case == "BE":
        if len(vals) != 1:
            raise ParameterError(name, value, "BE has one bumpy wall (the top): give one number")
        return None, vals[0]
    if len(vals) not in (1, 2):
        raise ParameterError(name, value, "give one number (both walls) or two (bottom, top)")
    return (vals[0], vals[-1])


def make_problem(case: str, U: float, model: Model, psi=None, H=None, wall_slip=None, wall_flux=None) -> Problem:
    """The problem of a case; ``wall_slip`` and ``wall_flux`` (one number or a (bottom, top)
    pair) impose the slip and the energy flux into the flow at the bumpy wall(s) in place of
    Eqs. 11 and 12 (see :class:`Boundary` for the convention)."""
    case = case.upper()
    if case not in CASES:
        raise ParameterError("case", case, f"must be one of {', '.join(CASES)}")
    (sb, st), (qb, qt) = _wall_values(case, "wall_slip", wall_slip), _wall_values(case, "wall_flux", wall_flux)
    if case == "EE":
        return Problem(model, Boundary("erodible"), Boundary("erodible"), U)
    if case == "BE":
        return Problem(model, Boundary("erodible"), Boundary("bumpy", psi, st, qt), U)
    return Problem(model, Boundary("bumpy", psi, sb, qb), Boundary("bumpy", psi, st, qt), U, H)


# ---------------------------------------------------------------------- boundary terms
def _flux_and_slip(model: Model, b: Boundary, nu: float, s: float):
    """Energy flux *into the flow* from the boundary and the slip; each as (value, d/dnu, d/ds)."""
    if b.kind == "erodible":
        return model.erodible_flux(nu, s), (0.0, 0.0, 0.0)
    if b.kind == "bumpy":
        if b.slip is not None and b.flux is not None:
            return (b.flux, 0.0, 0.0), (b.slip, 0.0, 0.0)
        q, u = model.bumpy_flux(nu, s, b.psi)
        return (q if b.flux is None else (b.flux, 0.0, 0.0)), (u if b.slip is None else (b.slip, 0.0, 0.0))
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


def imposed(problem: Problem) -> bool:
    """Whether a wall value of the problem is imposed in place of Eq. 11 or 12."""
    return any(b.slip is not None or b.flux is not None for b in (problem.bottom, problem.top))


def _collapse_limit(problem: Problem, case: str) -> dict:
    """The BE band's minimum velocity (of Eqs. 11-12; none when a wall value is imposed)."""
    return be_collapse_limit(problem.model, problem.top.psi) if case == "BE" and not imposed(problem) else {}


# ---------------------------------------------------------------------- residual and Jacobian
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
    """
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
    (qb, qb_n, qb_s), (ub, ub_n, ub_s) = _flux_and_slip(m, problem.bottom, nub, s)
    (qt, qt_n, qt_s), (ut, ut_n, ut_s) = _flux_and_slip(m, problem.top, nut, s)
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


_SIGNS = np.array([[1.0], [-1.0]])  # +delta on the w rows, -delta on the Q rows


FLUX_FLOOR = 1e-3  # fluxes are measured against max(|Q|, FLUX_FLOOR * s U), the work of the stress


def _flux_scales(Z: np.ndarray, N: int, U) -> np.ndarray:
    """The flux scale of each of a stack of states Z (B, n) at velocities U."""
    return np.maximum(np.maximum(np.abs(Z[:, N + 1:2 * N + 2]).max(axis=1), FLUX_FLOOR * np.abs(Z[:, 2 * N + 2]) * U),
                      1e-300)


def _flux_scale(problem: Problem, z, N) -> float:
    return float(_flux_scales(z[None, :], N, problem.U)[0])


def _scales(problem, z, N):
    """Scales of the unknowns for the step norm: w absolutely (a relative change of nu_s - nu),
    Q against the flux scale, s and delta relatively."""
    sc = np.empty_like(z)
    sc[:N + 1] = 1.0
    sc[N + 1:2 * N + 2] = _flux_scale(problem, z, N)
    sc[-2] = abs(z[-2])
    sc[-1] = abs(z[-1])
    return sc


MAX_LOG_STEP = 2.0  # a damped step changes nu_s - nu by at most a factor e^2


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


_GETRF, _GETRS = scipy.linalg.get_lapack_funcs(("getrf", "getrs"), (np.empty((2, 2)),))


def _factor(Jm):
    """LU factors of the Newton matrix (LAPACK getrf, without scipy's per-call checks), or
    None if it is singular or not finite."""
    lu, piv, info = _GETRF(Jm)
    if info != 0 or not np.isfinite(lu).all():
        return None
    return lu, piv


def _lu_solve(lu, b):
    x, info = _GETRS(lu[0], lu[1], b)
    return x


def newton(problem: Problem, z0: np.ndarray, N: int, tol: float, max_iter: int = MAX_ITER):
    """Damped Newton iteration with chord steps near convergence.

    Far from the solution each step gets a fresh Jacobian and affine-invariant damping
    (accepted when the simplified Newton correction shrinks).  Once the scaled steps are small,
    the factorised Jacobian is reused (chord steps) while they contract by CHORD_CONTRACTION.
    Returns ``(z, status, iterations, lu)``; ``lu`` factorises a Jacobian near ``z``.
    """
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
            R, Jm = residual(problem, z, N)
            lu, fresh = _factor(Jm), True
            if lu is None:
                return z, "singular", it, None
            dz = -_lu_solve(lu, R)
            norm = float((np.abs(dz) / sc).max())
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
            R, Jm = residual(problem, z, N)
            lu = _factor(Jm)
            if lu is None:
                return z, "singular", it, None
            dz = -_lu_solve(lu, R)
            norm = float((np.abs(dz) / sc).max())
            alpha = min(1.0, _max_step(problem, z, dz, N))
        while True:
            if alpha < DAMPING_MIN:
                status = "out_of_domain" if _max_step(problem, z, dz, N) < DAMPING_MIN else "max_iterations"
                return z, status, it, lu
            trial = z + alpha * dz
            with np.errstate(all="ignore"):
                Rt, _ = residual(problem, trial, N, jacobian=False)
            if np.isfinite(Rt).all():
                dbar = _lu_solve(lu, Rt)
                if float((np.abs(dbar) / sc).max()) <= (1.0 - alpha / 4.0) * norm:
                    break
            alpha /= 2.0
        z = trial
        R, Jm = residual(problem, z, N)
        fresh, prev = True, math.inf
    return z, "max_iterations", max_iter, lu


# ---------------------------------------------------------------------- the result
@dataclass
class Solution:
    """The result of a solve, converged or not (check ``status`` or ``converged``).

    Profiles are on the mesh ``y`` (in d, from the lower boundary); ``stress_ratio`` is s/p,
    ``thickness`` delta/d, ``inertial_parameter`` U/delta (velocities in (p/rho)^(1/2)).
    ``T`` and ``u`` are computed from ``nu`` on first use.
    """

    case: str
    U: float
    params: dict
    status: str
    message: str
    stress_ratio: float = math.nan
    thickness: float = math.nan
    y: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    nu: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    Q: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    slip_bottom: float = math.nan
    slip_top: float = math.nan
    iterations: int = 0
    nodes: int = 0
    residual: float = math.nan
    resolution: float = math.nan
    solve_time: float = 0.0
    limit: dict = field(default_factory=dict)
    boundary_conditions: dict = field(default_factory=dict)
    _z: np.ndarray | None = field(default=None, repr=False)
    _lu: tuple | None = field(default=None, repr=False)
    _problem: Problem | None = field(default=None, repr=False)

    @property
    def physical(self) -> bool:
        """Whether the profiles lie in 0 < nu < nu_s with s > 0 and delta > 0."""
        if self._problem is None or not self.nu.size or self._z is None:
            return False
        x = self._x()  # nu_s - nu, exact even where nu rounds to nu_s
        return bool(((self.nu > 0) & (x > 0)).all() and self.stress_ratio > 0 and self.thickness > 0)

    def _x(self):
        """nu_s - nu at the nodes, exactly (from the unknown w = ln(nu_s - nu))."""
        return np.exp(self._z[:self.nodes])

    @functools.cached_property
    def T(self) -> np.ndarray:
        """Granular temperature T = p/(rho f1(nu)), in p/rho."""
        if not self.physical:
            return np.full(self.nu.shape, math.nan)
        m = self._problem.model
        return 1.0 / (m.a1 * m.phi(self.nu, self._x())[0])

    @functools.cached_property
    def u(self) -> np.ndarray:
        """Mean velocity, from u(0) = slip_bottom and u' = s B(nu) integrated spectrally."""
        if not self.physical:
            return np.full(self.nu.shape, math.nan)
        B = self._problem.model.interior(self.nu, self._x())[2]
        return self.slip_bottom + self.thickness * self.stress_ratio * cheb.cumulative(B)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def regime(self) -> str:
        """``thin_band`` where delta < THIN_BAND_THICKNESS (continuum assumption fails), else
        ``continuum``; independent of ``status``, which describes the numerics."""
        d = self.thickness
        return "thin_band" if math.isfinite(d) and 0 < d < THIN_BAND_THICKNESS else "continuum"

    @property
    def regime_message(self) -> str:
        return REGIME_MESSAGES[self.regime].format(limit=THIN_BAND_THICKNESS, delta=self.thickness)

    @property
    def success(self) -> bool:
        return self.converged

    @property
    def inertial_parameter(self) -> float:
        return self.U / self.thickness if self.thickness and math.isfinite(self.thickness) else math.nan

    def profile(self, y_new) -> dict:
        """nu, u, T, Q interpolated (spectrally) at positions y_new in d, 0 <= y <= delta."""
        if not self.converged:
            raise ValueError(f"solution has status {self.status!r}: no profile to interpolate")
        y_new = np.asarray(y_new, dtype=float)
        if np.any(y_new < -1e-12 * self.thickness) or np.any(y_new > self.thickness * (1 + 1e-12)):
            raise ParameterError("y", None, f"must lie in [0, delta] = [0, {self.thickness:.6g}]")
        xi = np.clip(y_new / self.thickness, 0.0, 1.0)
        vals = cheb.interpolate(np.vstack([self.nu, self.u, self.T, self.Q]), xi.ravel())
        return {k: vals[i].reshape(y_new.shape) for i, k in enumerate(("nu", "u", "T", "Q"))}

    def summary(self) -> dict:
        """A JSON-ready dict (non-finite numbers become None)."""
        def num(x):
            return float(x) if x is not None and math.isfinite(x) else None

        d = {"case": self.case, "U": self.U, "stress_ratio": num(self.stress_ratio),
             "thickness": num(self.thickness), "status": self.status, "message": self.message,
             "converged": self.converged, "regime": self.regime, "regime_message": self.regime_message,
             "thin_band_threshold": THIN_BAND_THICKNESS, "inertial_parameter": num(self.inertial_parameter),
             "slip_bottom": num(self.slip_bottom), "slip_top": num(self.slip_top),
             "nu_bottom": num(self.nu[0]) if self.nu.size else None,
             "nu_top": num(self.nu[-1]) if self.nu.size else None,
             "nu_max": num(self.nu.max()) if self.nu.size else None,
             "nu_min": num(self.nu.min()) if self.nu.size else None,
             "iterations": self.iterations, "nodes": self.nodes, "residual": num(self.residual),
             "solve_time_s": self.solve_time, **{k: v for k, v in self.params.items() if not callable(v)}}
        if self.boundary_conditions:
            d["boundary_conditions"] = self.boundary_conditions
        if self.limit:
            d["limit"] = {k: num(v) if isinstance(v, float) else v for k, v in self.limit.items()}
        return d

    def report(self) -> str:
        lines = [f"case {self.case}, U = {self.U:g} (p/rho)^1/2: {self.status}", f"  {self.message}"]
        if self.regime != "continuum":
            lines.append(f"  regime {self.regime}: {self.regime_message}")
        if self.converged:
            lines += [f"  s/p            = {self.stress_ratio:.10g}",
                      f"  delta/d        = {self.thickness:.10g}",
                      f"  U/delta        = {self.inertial_parameter:.6g}",
                      f"  slips          = {self.slip_bottom:.6g} (bottom), {self.slip_top:.6g} (top)",
                      f"  nu             = {self.nu.min():.6g} .. {self.nu.max():.6g}",
                      f"  nodes, iters   = {self.nodes}, {self.iterations}; residual {self.residual:.2e}"]
        return "\n".join(lines)


# ---------------------------------------------------------------------- building blocks
def _homogeneous(m: Model, nu):
    """(s/p, shear rate u') of simple shear at nu."""
    ratio, rate = m.simple_shear(nu)
    return float(ratio), float(rate)


def be_collapse_limit(m: Model, psi: float) -> dict:
    """The BE band as delta -> 0: nu -> nu_bed, Q(0) = Q(delta) so Q_B + Q_E = 0 fixes s, and
    U -> u_B(nu_bed, s).  Below this U no BE band exists."""
    nu = m.nu_bed

    def g(log_s):
        s = math.exp(log_s)
        return m.bumpy_flux(nu, s, psi)[0][0] + m.erodible_flux(nu, s)[0]

    lo, hi = math.log(1e-6), math.log(1e6)
    if g(lo) * g(hi) > 0:
        return {}
    s_star = math.exp(scipy.optimize.brentq(g, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))
    U_min = float(m.bumpy_slip(nu, s_star, psi)[0])
    return {"U_min": U_min, "stress_ratio": s_star, "nu_bed": nu}


def cold_guess(problem: Problem, N: int) -> np.ndarray:
    """A uniform-shear starting point: nu uniform, s and shear rate of simple shear at that nu."""
    m = problem.model
    xi = cheb.grid(N)[0]

    def slips(nu, s):
        return sum(float(_flux_and_slip(m, b, nu, s)[1][0]) for b in (problem.bottom, problem.top))

    if problem.closure == "holdup":
        def mismatch(nu):
            s, rate = _homogeneous(m, nu)
            return problem.U - slips(nu, s) - rate * math.pi * problem.H / (6.0 * nu)

        lo, hi = 0.3, m.nu_s * (1 - 1e-9)
        try:
            nu0 = scipy.optimize.brentq(mismatch, lo, hi, xtol=1e-12) if mismatch(lo) * mismatch(hi) < 0 else hi
        except ValueError:
            nu0 = 0.5 * (lo + hi)
        nu0 = min(nu0, m.nu_s * (1 - 1e-6))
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
    xi = cheb.grid(N_new)[0]
    vals = cheb.interpolate(np.vstack([w, Q]), xi)
    return np.concatenate([vals[0], vals[1], [s, delta]])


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
    (qb, _, _), (ub, _, _) = _flux_and_slip(m, problem.bottom, nu[:, 0], s)
    (qt, _, _), (ut, _, _) = _flux_and_slip(m, problem.top, nu[:, -1], s)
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


def _build_solution(problem: Problem, case: str, params: dict, z, N, status, iters, t0, resolution=math.nan,
                    message=None, limit=None, lu=None, slips=None) -> Solution:
    m = problem.model
    sol = Solution(case=case, U=problem.U, params=params, status=status,
                   message=message or TERMINATION_MESSAGES[status], iterations=iters, nodes=N + 1,
                   resolution=resolution, limit=limit or {}, _problem=problem, _lu=lu)
    if z is not None:
        w, Q, s, delta = _unpack(z, N)
        nu = to_nu(problem, w)
        sol._z = z
        sol.stress_ratio, sol.thickness = float(s), float(delta)
        sol.y = delta * cheb.grid(N)[0]
        sol.nu, sol.Q = nu, Q.copy()
        if slips is not None:  # from the residual check, at the same state
            sol.slip_bottom, sol.slip_top = slips
        elif sol.physical:
            sol.slip_bottom = float(_flux_and_slip(m, problem.bottom, float(nu[0]), float(s))[1][0])
            sol.slip_top = float(_flux_and_slip(m, problem.top, float(nu[-1]), float(s))[1][0])
    sol.solve_time = time.perf_counter() - t0
    return sol


def _resolution(problem, z, N) -> float:
    """Last Chebyshev coefficients of nu relative to nu, and of Q relative to the flux scale."""
    return float(_resolution_batch(problem, z[None, :], N, problem.U)[0])


def _nodes_needed(problem, z, N, tol) -> int:
    """N at which the coefficients should reach tol, from their geometric decay rate."""
    w, Q, _, _ = _unpack(z, N)
    nu = to_nu(problem, w)
    need = N
    for v, scale in ((nu, float(np.mean(nu))), (Q, _flux_scale(problem, z, N))):
        c = np.abs(cheb.coefficients(v))
        k = np.arange(N // 2, N + 1)
        logc = np.log(np.maximum(c[k] / scale, 1e-300))
        if logc.max() <= math.log(tol):
            continue
        slope, intercept = np.polyfit(k, logc, 1)
        if slope < -0.05:  # geometric decay: extrapolate the fitted line down to tol
            need = max(need, int(math.ceil((intercept - math.log(tol)) / -slope)) + 2)
        else:
            need = max(need, int(math.ceil(N * REFINE_FACTOR)))
    return need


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
            cap = min(max_nodes, NODES_ACROSS_KINK) if kinks else max_nodes
            if N >= cap:
                msg = (f"{TERMINATION_MESSAGES['resolution']} Coefficient tail {res:.1e} > tol {tol:.0e} at "
                       f"{N + 1} nodes.")
                if kinks:
                    msg += (f" The profile crosses nu = {kinks[0]:g}, where g0 is only once continuously "
                            f"differentiable (the errata's blend), so the series converges only algebraically; "
                            f"a looser tol is reachable, and the dense-limit theory is outside its range there.")
                return _build_solution(problem, case, params, z, N, "resolution", total, t0, res, message=msg)
            N_new = min(cap, max(N + 4, min(_nodes_needed(problem, z, N, tol), 2 * N)))
            z, N = resample(z, N, N_new), N_new
        check, ub, ut = _residual_check(problem, z, N)
    limit = max(RESIDUAL_FACTOR * tol, RESIDUAL_FLOOR)
    status = "converged" if check <= limit else "residual"
    msg = None if status == "converged" else f"{TERMINATION_MESSAGES['residual']} Residual {check:.1e} > {limit:.0e}."
    sol = _build_solution(problem, case, params, z, N, status, total, t0, res, lu=lu, message=msg,
                          slips=(ub, ut) if status == "converged" else None)
    sol.residual = check
    return sol


# ---------------------------------------------------------------------- public API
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
    if f0 is not None:
        params["f0"] = repr(model.f0_form)
    return scene.case, model, params, scene.psi, scene.H


def _check_U(U):
    if isinstance(U, bool) or not isinstance(U, (int, float, np.floating, np.integer)) or not math.isfinite(U) or U < 0:
        raise ParameterError("U", U, "must be a finite number >= 0")
    return float(U)


def _check_tol(tol):
    if isinstance(tol, bool) or not isinstance(tol, (float, int)) or not (0 < tol < 1e-2):
        raise ParameterError("tol", tol, "must be a number in (0, 1e-2)")
    return float(tol)


def _no_shear(case, U, params, t0):
    return Solution(case=case, U=U, params=params, status="no_solution",
                    message="U = 0: without shear there is no steady collisional flow (s = 0 and the "
                            "dissipation C/s diverges).", solve_time=time.perf_counter() - t0)


def _no_band(case, U, params, limit, t0):
    return Solution(case=case, U=U, params=params, status="no_solution", limit=limit,
                    message=(f"No BE band for U <= U_min = {limit['U_min']:.6g}: as U -> U_min the band "
                             f"collapses to zero thickness (delta -> 0, s/p -> {limit['stress_ratio']:.6g})."),
                    solve_time=time.perf_counter() - t0)


def solve(case: str, U: float, *, e: float | None = None, epsilon: float | None = None,
          nu_s: float | None = None, psi: float | None = None, H: float | None = None,
          mu: float | None = None, g0=None, f0=None, model: Model | None = None, tol: float = 1e-10,
          nodes: int | None = None, max_nodes: int = NODES_MAX, guess: Solution | None = None,
          wall_slip=None, wall_flux=None) -> Solution:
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
    ``Solution.boundary_conditions`` records which conditions were imposed.
    """
    t0 = time.perf_counter()
    U = _check_U(U)
    tol = _check_tol(tol)
    case, model, params, psi, H = _model_and_params(case, e, epsilon, nu_s, psi, H, g0, f0, mu, model)
    problem = make_problem(case, U, model, psi, H, wall_slip, wall_flux)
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
    """The imposed wall values into the parameters a solution reports, as (bottom, top) pairs."""
    for key, attr in (("wall_slip", "slip"), ("wall_flux", "flux")):
        pair = [getattr(b, attr) for b in (problem.bottom, problem.top)]
        if any(v is not None for v in pair):
            params[key] = pair


def _solution_of(sol: Solution, problem: Problem) -> Solution:
    sol.boundary_conditions = {"bottom": problem.bottom.conditions, "top": problem.top.conditions}
    return sol


def _solve_with_fallback(problem, case, params, tol, nodes, max_nodes, guess, limit, t0):
    U = problem.U
    if U == 0:
        return _no_shear(case, U, params, t0)
    if limit and U <= limit["U_min"]:
        return _no_band(case, U, params, limit, t0)
    if guess is not None and guess._z is not None:
        N0, z0 = guess.nodes - 1, guess._z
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


ANCHOR_VELOCITIES = (1.0, 0.5, 2.0, 0.3, 3.0, 5.0, 10.0)
FALLBACK_RATIO = 1.2  # continuation from an anchor changes U by at most this factor per step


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
    N = sol.nodes - 1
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
        prev = [(v, start._z, start.nodes - 1, _tangent(_with(problem, attr, v), attr, v, start))]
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
            prev = (prev + [(float(target), sol._z, sol.nodes - 1, _tangent(p, attr, target, sol))])[-2:]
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
    prev2 = (prev + [(mid, half._z, half.nodes - 1, _tangent(_with(problem, attr, mid), attr, mid, half))])[-2:]
    return _step_to(problem, case, par, attr, target, prev2, tol, max_nodes, depth + 1, p)


def sweep(case: str, U_values: Sequence[float], *, e=None, epsilon=None, nu_s=None, psi=None, H=None,
          mu=None, g0=None, f0=None, model: Model | None = None, tol: float = 1e-10,
          max_nodes: int = NODES_MAX, batch: bool = True, wall_slip=None, wall_flux=None) -> list[Solution]:
    """Solutions at each U, returned in the order given.

    Continuation starts at the value nearest U = 1 (where a cold start is reliable) and goes
    outwards in both directions, with a tangent predictor and step halving where Newton fails.
    With ``batch`` (the default) and at least BATCH_MIN_POINTS values, continuation visits
    only anchors at most a factor ANCHOR_RATIO apart in U; the points between them start
    from the Hermite interpolant of the anchors and are solved together by one stacked Newton
    iteration, each point accepted by the same tests as a single solve (any that fails one is
    solved again by continuation from its nearest anchor).  ``wall_slip`` and ``wall_flux``
    impose wall values as in :func:`solve`.
    """
    U_values = [_check_U(U) for U in U_values]
    tol = _check_tol(tol)
    case, model, params, psi, H = _model_and_params(case, e, epsilon, nu_s, psi, H, g0, f0, mu, model)
    if not U_values:
        return []
    problem = make_problem(case, U_values[0], model, psi, H, wall_slip, wall_flux)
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


BATCH_MIN_POINTS = 6    # sweeps of fewer (solvable) points go point by point
ANCHOR_RATIO = 2.0      # anchors of a batched sweep are at most this factor apart in U
BATCH_MAX_ITER = 8      # full Newton steps for the stacked points before they go point by point
BATCH_FULL_STEP = 0.05  # the largest (scaled) full step a stacked point may take; each must contract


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
    N = max(s.nodes for s in anchors.values()) - 1
    table = {}
    for i, sol in anchors.items():
        t = _tangent(sol._problem, "U", sol.U, sol)
        if t is None:
            return None
        n0 = sol.nodes - 1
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
            prev = [(asol.U, asol._z, asol.nodes - 1, _tangent(asol._problem, "U", asol.U, asol))]
            sol = _step_to(problem, case, params, "U", float(Ur[r]), prev, tol, max_nodes, 0, p)
            sol.solve_time = time.perf_counter() - t_sol
        sol.limit = limit
        out[ok[i]] = sol
    return out


def _newton_batch(problem: Problem, Z: np.ndarray, U: np.ndarray, N: int, tol: float):
    """Full Newton steps, with a fresh Jacobian each, for a stack of states of problems that
    differ only in U; stops each by the tests of :func:`newton`.  A point whose step is not
    small, not finite or not contracting is dropped (done False) for the caller to redo.
    Returns (Z, done, iterations)."""
    B, n = Z.shape
    n1 = N + 1
    done = np.zeros(B, dtype=bool)
    iters = np.zeros(B, dtype=int)
    prev = np.full(B, np.inf)
    act = np.arange(B)
    w_empty = problem.model._w_empty
    for it in range(1, BATCH_MAX_ITER + 1):
        if not act.size:
            break
        Za = Z[act]
        R, J = residual(problem, Za, N, U=U[act])
        try:
            dZ = -np.linalg.solve(J, R[..., None])[..., 0]
        except np.linalg.LinAlgError:  # a singular matrix somewhere: let each point go alone
            break
        s, delta = Za[:, 2 * n1], Za[:, 2 * n1 + 1]
        qs = _flux_scales(Za, N, U[act])
        norm = np.maximum(np.maximum(np.abs(dZ[:, :n1]).max(axis=1), np.abs(dZ[:, n1:2 * n1]).max(axis=1) / qs),
                          np.maximum(np.abs(dZ[:, 2 * n1]) / np.abs(s), np.abs(dZ[:, 2 * n1 + 1]) / np.abs(delta)))
        good = (norm < BATCH_FULL_STEP) & (Za[:, :n1].max(axis=1) + 2.0 * norm < w_empty) & (norm < prev[act])
        theta = norm / prev[act]
        conv = good & ((norm < tol) | ((theta > 0) & (theta < CHORD_CONTRACTION)
                                       & (theta * norm / (1.0 - theta) < STOP_FACTOR * tol)))
        Z[act[good]] = Za[good] + dZ[good]
        iters[act] = it
        prev[act] = norm
        done[act[conv]] = True
        act = act[good & ~conv]
    return Z, done, iters


def _resolution_batch(problem: Problem, Z: np.ndarray, N: int, U) -> np.ndarray:
    """:func:`_resolution` of each of a stack of states: the largest of the last three Chebyshev
    coefficients of nu relative to its mean, and of Q relative to the flux scale."""
    n1 = N + 1
    nu = problem.model.nu_s - np.exp(Z[:, :n1])
    Q = Z[:, n1:2 * n1]
    T = cheb.tail_matrix(N)
    qs = _flux_scales(Z, N, U)
    return np.maximum(np.abs(nu @ T.T).max(axis=1) / nu.mean(axis=1), np.abs(Q @ T.T).max(axis=1) / qs)


def continuation(case: str, name: str, values: Sequence[float], *, U: float, tol: float = 1e-10,
                 g0=None, f0=None, **params) -> list[Solution]:
    """Solutions along any one of H, psi, e, epsilon or nu_s (or U) with the others fixed,
    visited in the order given."""
    allowed = ("U", "H", "psi", "e", "epsilon", "nu_s")
    if name not in allowed:
        raise ParameterError("name", name, f"must be one of {', '.join(allowed)}")
    if name == "U":
        return sweep(case, values, tol=tol, g0=g0, f0=f0, **params)
    tol = _check_tol(tol)
    values = [float(v) for v in values]
    for v in values:  # validate every value before any work
        _model_and_params(case, **{k: params.get(k) for k in ("e", "epsilon", "nu_s", "psi", "H")} | {name: v},
                          g0=g0, f0=f0)
    case, model, base, psi, H = _model_and_params(
        case, **{k: params.get(k) for k in ("e", "epsilon", "nu_s", "psi", "H")} | {name: values[0]}, g0=g0, f0=f0)
    problem = make_problem(case, _check_U(U), model, psi, H)
    return _continue(problem, case, base, values, tol, NODES_MAX, attr=name)


def solve_scene(scene: Scene, **kw) -> Solution:
    """Solve the theory for a scene (its case, U and material)."""
    return solve(scene.case, scene.U, **scene.theory_params(), **kw)
