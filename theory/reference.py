"""A plain ``scipy.integrate.solve_bvp`` transcription of the paper, kept as an independent check.

It shares nothing with :mod:`theory.solver` but the Table I coefficient functions
``f1..f4, f0, g0`` of :class:`~theory.model.Model`: the equations are written as printed
(Eqs. 2-12 with the errata), with ``u`` kept as an ODE variable, the hold-up as a fourth ODE,
and the gap and the shear stress as unknown parameters, exactly as the paper set the problem
up for MATLAB's ``bvp4c``.  The Jacobian is left to ``solve_bvp``'s finite differences.  It is
the baseline of the speed benchmark and the second formulation of the agreement tests.
"""

from __future__ import annotations

import math

import numpy as np

from theory.model import Model

P = RHO = D = 1.0  # the units


def _T(m: Model, nu):
    return P / (RHO * m.f1(nu))  # Eq. (2)


def _L(m: Model, nu, du):
    return m.f0(nu) * du * D**2 / np.sqrt(_T(m, nu))  # Eq. (6)


def _dlnf1(m: Model, nu):
    ph, ph1, _ = m.phi(nu)
    return ph1 / ph  # f1 = 2(1+e) nu G = 2(1+e) phi


def rhs(m: Model, nu, Q, s):
    """(nu', u', Q') from Eqs. (7)-(9)."""
    T = _T(m, nu)
    dnu = Q / (RHO * D * T**1.5 * m.f4(nu) * _dlnf1(m, nu))  # (7)
    du = s / (RHO * D * np.sqrt(T) * m.f2(nu))  # (8)
    gamma = RHO * m.f3(nu) / _L(m, nu, du) * T**1.5  # (4)
    dQ = s * s / (RHO * D * np.sqrt(T) * m.f2(nu)) - gamma  # (9)
    return dnu, du, dQ


def Q_E(m: Model, nu, s):
    T = _T(m, nu)
    L = _L(m, nu, s / (RHO * D * np.sqrt(T) * m.f2(nu)))
    return -2 * P * np.sqrt(T) * np.sqrt(3 * m.M * (1 - m.epsilon) * D / (math.pi * L))  # (10), d/L


def u_B(m: Model, nu, s, psi):
    T = _T(m, nu)
    G = nu * m.g0(nu)
    B = math.pi * (1 + 5 / (8 * G)) / (2**0.5 * 12)
    num = 1 - (5 * (1 + m.e) / (2**2.5 * m.J)) * (1 + B) * math.sin(psi) ** 2
    den = (2 / 3) * (2 / math.sin(psi) ** 2 * (1 - math.cos(psi)) - math.cos(psi))  # errata
    return (num / den + 5 * (1 + m.e) / (2**1.5 * m.J)) * math.sqrt(math.pi / 2) * (s / P) * np.sqrt(T)  # (11)


def Q_B(m: Model, nu, s, psi):
    T = _T(m, nu)
    L = _L(m, nu, s / (RHO * D * np.sqrt(T) * m.f2(nu)))
    return s * u_B(m, nu, s, psi) - (2**1.5 * (1 - math.cos(psi)) / math.sin(psi) ** 2 / math.sqrt(math.pi)) \
        * (1 - m.epsilon) * D / L * P * np.sqrt(T)  # (12), d/L


def _stacked(out, bb: bool, delta, nu):
    """The right-hand sides ``out`` as solve_bvp takes them, with the hold-up's (BB) appended."""
    if bb:
        out.append(delta * 6 / math.pi * nu)
    return np.vstack(out)


def _boundary(m: Model, case: str, U, psi, H, ya, yb, na, nb, s, bed):
    """The boundary residuals of ``case``, ``na``, ``nb`` the volume fractions at the two ends
    and ``bed`` the residual of the bed condition (EE, BE)."""
    if case == "EE":
        return np.array([ya[1], yb[1] - U, ya[2] - Q_E(m, na, s), yb[2] + Q_E(m, nb, s), bed])
    if case == "BE":
        return np.array([ya[1], yb[1] - (U - u_B(m, nb, s, psi)), ya[2] - Q_E(m, na, s),
                         yb[2] + Q_B(m, nb, s, psi), bed])
    return np.array([ya[1] - u_B(m, na, s, psi), yb[1] - (U - u_B(m, nb, s, psi)),
                     ya[2] - Q_B(m, na, s, psi), yb[2] + Q_B(m, nb, s, psi), ya[3], yb[3] - H])


def _solve_bvp(fun, bc, guess, tol: float, max_nodes: int):
    import scipy.integrate
    xi, y0, p0 = guess
    with np.errstate(all="ignore"):
        res = scipy.integrate.solve_bvp(fun, bc, xi, y0, p=np.asarray(p0, float), tol=tol, max_nodes=max_nodes,
                                        bc_tol=tol)
    return res.p[0], res.p[1], res


def solve_reference(case: str, U: float, model: Model, psi: float | None = None, H: float | None = None,
                    guess=None, tol: float = 1e-6, max_nodes: int = 100000, n_mesh: int = 41):
    """solve_bvp on xi in [0, 1]; returns (s, delta, result).  ``guess`` = (xi, y, (s, delta))."""
    m = model
    bb = case == "BB"

    def fun(xi, y, p):
        s, delta = p
        nu, Q = y[0], y[2]
        dnu, du, dQ = rhs(m, nu, Q, s)
        return _stacked([delta * dnu, delta * du, delta * dQ], bb, delta, nu)

    def bc(ya, yb, p):
        s, delta = p
        nu_bed = m.nu_bed  # 0.99 nu_s unless the model moves the bed
        return _boundary(m, case, U, psi, H, ya, yb, ya[0], yb[0], s, ya[0] - nu_bed)

    return _solve_bvp(fun, bc, guess, tol, max_nodes)


def guess_from(solution, n_mesh: int = 41):
    """A solve_bvp starting guess (xi, y, p) from a collocation Solution (or its perturbation)."""
    xi = np.linspace(0, 1, n_mesh)
    prof = solution.profile(xi * solution.thickness)
    rows = [prof["nu"], prof["u"], prof["Q"]]
    if solution.case == "BB":
        from scipy.integrate import cumulative_trapezoid
        rows.append(cumulative_trapezoid(6 / math.pi * solution.thickness * prof["nu"], xi, initial=0.0))
    return xi, np.vstack(rows), (solution.stress_ratio, solution.thickness)


def solve_log(case: str, U: float, model: Model, psi: float | None = None, H: float | None = None,
              guess=None, tol: float = 1e-6, max_nodes: int = 100000):
    """The strong plain formulation: :func:`solve_reference` with the volume fraction carried
    as ``l = ln(1 - nu/nu_s)`` (smooth up to jamming, nu < nu_s by construction), the same
    equations and boundary conditions, and solve_bvp's own finite-difference Jacobian.
    ``guess`` = (xi, y, (s, delta)) with y in the variables of :func:`solve_reference`
    (nu, u, Q[, hold-up]); returns (s, delta, result) with ``result.y[0]`` = l."""
    m = model
    bb = case == "BB"
    nu_s = m.nu_s

    def nu_of(l):
        return nu_s * -np.expm1(l)

    def fun(xi, y, p):
        s, delta = p
        nu = nu_of(y[0])
        dnu, du, dQ = rhs(m, nu, y[2], s)
        return _stacked([-delta * dnu / (nu_s - nu), delta * du, delta * dQ], bb, delta, nu)

    def bc(ya, yb, p):
        s, _ = p
        na, nb = nu_of(ya[0]), nu_of(yb[0])
        l_bed = math.log1p(-m.nu_bed / nu_s)
        return _boundary(m, case, U, psi, H, ya, yb, na, nb, s, ya[0] - l_bed)

    return _solve_bvp(fun, bc, guess, tol, max_nodes)


def to_log_guess(guess, model: Model):
    """A :func:`solve_reference` guess (xi, y, p) in the variables of :func:`solve_log`."""
    xi, y, p = guess
    y = np.array(y, dtype=float)
    y[0] = np.log1p(-np.minimum(y[0], model.nu_s * (1 - 1e-15)) / model.nu_s)
    return xi, y, p
