"""The coefficients of the paper's model (the g0 of Vescovi et al. above nu = 0.4, the f0 of
Table I with exponent 3/2, a constant f2 ratio) in few array operations: the same formulas as
:class:`theory.model.G0Paper`, :class:`theory.model.F0Paper` and :meth:`theory.model.Model._abc`,
with the constants gathered once per model.  The solver evaluates them at every Newton step on
a few dozen nodes, where the cost is the number of operations, not their size.  A model with
any other form (or nodes with nu <= 0.4) takes the general path of :class:`theory.model.Model`.

The formulas are functions of plain arithmetic (:func:`g0_terms`, :func:`f0_terms`,
:func:`interior_terms`, :func:`point_terms`, and :func:`slip_coefficient` of the bumpy walls,
which :class:`theory.model.Model` uses for any g0): numpy evaluates them on arrays, and
:mod:`theory.compiled` compiles the same functions with numba for one node at a time.  ``k`` is
:attr:`PaperCoefficients.constants` or the constants of the compiled kernels, which begin with
the same entries.
"""

from __future__ import annotations

import math

import numpy as np

#: pi/(12 sqrt(2)), the constant of the slip coefficient of Eq. (11)
SLIP_C = math.pi / (12.0 * math.sqrt(2.0))


def g0_terms(k, x, second):
    """(nu, g0, g0', g0'') at x = nu_s - nu (nu > 0.4); g0'' only with ``second`` (else 0.0)."""
    nus, Dinv = k[0], k[2]
    nu = nus - x
    iom = 1.0 / ((1.0 - nus) + x)   # 1/(1 - nu)
    iom3 = iom * iom * iom
    gcs = ((1.0 - 0.5 * nus) + 0.5 * x) * iom3
    iom4 = iom3 * iom
    gcs1 = ((2.5 - nus) + x) * iom4
    rx = 1.0 / x
    q = (2.0 * nus - 0.8) - x      # nu + nu_s - 0.8
    f = (x * Dinv) * q
    f1 = ((0.8 - 2.0 * nus) * Dinv) + (2.0 * Dinv) * x
    g = f * gcs + 2.0 * (rx - q * Dinv)
    rx2 = rx * rx
    g1 = f1 * gcs + f * gcs1 + 2.0 * (rx2 - Dinv)
    g2 = 0.0
    if second:
        gcs2 = ((9.0 - 3.0 * nus) + 3.0 * x) * (iom4 * iom)
        g2 = (2.0 * f1) * gcs1 + f * gcs2 - (2.0 * Dinv) * gcs + 4.0 * (rx2 * rx)
    return nu, g, g1, g2


def f0_terms(k, nu, x):
    """(f0, f0'/f0) at nu (x = nu_s - nu)."""
    gap = 1.0 / ((k[5] - k[0]) + x)  # 1/(nu_c - nu)
    K = 1.0 + (k[3] * gap) * (nu - k[4])
    return k[6] * K * np.sqrt(K), (k[10] * gap * gap) / K


def interior_terms(k, x, derivatives):
    """(nu, A, A', B, B', C, C') of :meth:`theory.model.Model.interior` at x = nu_s - nu; the
    derivatives only with ``derivatives`` (else 0.0)."""
    nu, g, g1, g2 = g0_terms(k, x, derivatives)
    nu2 = nu * nu
    ph = nu2 * g
    ph1 = (2.0 * nu) * g + nu2 * g1
    f0, lf01 = f0_terms(k, nu, x)
    rt = np.sqrt(ph)
    ir = 1.0 / rt
    A = k[7] * (ph * rt) / ph1
    B = k[8] * ir
    C = (k[9] * ir) / f0
    if not derivatives:
        return nu, A, 0.0, B, 0.0, C, 0.0
    ph2 = 2.0 * g + (4.0 * nu) * g1 + nu2 * g2
    lp = ph1 / ph
    hl = -0.5 * lp
    return nu, A, A * (1.5 * lp - ph2 / ph1), B, hl * B, C, C * (hl - lf01)


def point_terms(k, nu):
    """(g0, g0', phi, phi', f0, f0') at boundary values of nu (> 0.4)."""
    x = k[0] - nu
    _, g, g1, _ = g0_terms(k, x, False)
    f0, lf01 = f0_terms(k, nu, x)
    nu2 = nu * nu
    return g, g1, nu2 * g, (2.0 * nu) * g + nu2 * g1, f0, f0 * lf01


def slip_coefficient(nu, g, g1, D, k1, k2, sin2):
    """(c, dc/dnu) of the slip velocity ``u_B = c (pi/2)^(1/2) s/(a1 phi)^(1/2)`` of Eq. (11)
    (errata) at nu, with g0 and g0' there and the constants D, k1, k2, sin^2 psi of
    :meth:`theory.model.Model.bumpy_constants`."""
    G, G1 = nu * g, g + nu * g1
    Bc = SLIP_C * (1.0 + 5.0 / (8.0 * G))
    Bc1 = -SLIP_C * 5.0 / (8.0 * G * G) * G1
    return (1.0 - k1 * (1.0 + Bc) * sin2) / D + k2, -k1 * sin2 * Bc1 / D


class PaperCoefficients:
    """The constants of the paper's g0 and f0 and of A, B, C for one model."""

    def __init__(self, nu_s: float, coeff: float, nu_0: float, nu_c: float, epsilon: float, R: float,
                 cA: float, cB: float, cC: float):
        self.nu_s = nu_s
        self.x_dilute = nu_s - 0.4  # x = nu_s - nu at and beyond which g0 is Carnahan-Starling's
        c = coeff * (1.0 - epsilon)
        #: the k of the formulas: nu_s, x_dilute, 1/(nu_s - 0.4)^2, c = coeff (1 - epsilon) of f0's
        #: K = 1 + c (nu - nu_0)/(nu_c - nu), nu_0, nu_c, R, cA, cB, cC and 1.5 c (nu_c - nu_0)
        self.constants = (nu_s, self.x_dilute, 1.0 / (nu_s - 0.4) ** 2, c, nu_0, nu_c, R, cA, cB, cC,
                          1.5 * c * (nu_c - nu_0))

    def applies(self, x) -> bool:
        """Whether every node is above nu = 0.4 (and finite), where these formulas hold."""
        return bool(x.max() < self.x_dilute)

    def interior(self, x, derivatives: bool = True):
        """(A, A', B, B', C, C') of :meth:`theory.model.Model.interior`, or (A, B, C)."""
        _, A, A1, B, B1, C, C1 = interior_terms(self.constants, x, derivatives)
        return (A, A1, B, B1, C, C1) if derivatives else (A, B, C)

    def point(self, nu):
        """(g0, g0', phi, phi', f0, f0') at an array of boundary values of nu (> 0.4)."""
        return point_terms(self.constants, nu)
