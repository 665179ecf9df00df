"""The coefficients of the paper's model (the g0 of Vescovi et al. above nu = 0.4, the f0 of
Table I with exponent 3/2, a constant f2 ratio) in few array operations: the same formulas as
:class:`theory.model.G0Paper`, :class:`theory.model.F0Paper` and :meth:`theory.model.Model._abc`,
with the constants gathered once per model.  The solver evaluates them at every Newton step on
a few dozen nodes, where the cost is the number of operations, not their size.  A model with
any other form (or nodes with nu <= 0.4) takes the general path of :class:`theory.model.Model`.
"""

from __future__ import annotations

import numpy as np


class PaperCoefficients:
    """The constants of the paper's g0 and f0 and of A, B, C for one model."""

    def __init__(self, nu_s: float, coeff: float, nu_0: float, nu_c: float, epsilon: float, R: float,
                 cA: float, cB: float, cC: float):
        self.nu_s = nu_s
        self.x_dilute = nu_s - 0.4  # x = nu_s - nu at and beyond which g0 is Carnahan-Starling's
        self.Dinv = 1.0 / (nu_s - 0.4) ** 2
        self.c = coeff * (1.0 - epsilon)
        self.nu_0, self.nu_c, self.R = nu_0, nu_c, R
        self.cA, self.cB, self.cC = cA, cB, cC
        self.kf = 1.5 * self.c * (nu_c - nu_0)  # 3/2 of the numerator of K'

    def applies(self, x) -> bool:
        """Whether every node is above nu = 0.4 (and finite), where these formulas hold."""
        return bool(x.max() < self.x_dilute)

    def g0(self, x, order: int = 2):
        """(nu, g0, g0', g0'' or None) at x = nu_s - nu (nu > 0.4)."""
        nus, Dinv = self.nu_s, self.Dinv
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
        g2 = None
        if order >= 2:
            gcs2 = ((9.0 - 3.0 * nus) + 3.0 * x) * (iom4 * iom)
            g2 = (2.0 * f1) * gcs1 + f * gcs2 - (2.0 * Dinv) * gcs + 4.0 * (rx2 * rx)
        return nu, g, g1, g2

    def f0(self, nu, x):
        """(f0, f0'/f0) at nu (x = nu_s - nu)."""
        gap = 1.0 / ((self.nu_c - self.nu_s) + x)  # 1/(nu_c - nu)
        K = 1.0 + (self.c * gap) * (nu - self.nu_0)
        return self.R * K * np.sqrt(K), (self.kf * gap * gap) / K

    def interior(self, x, derivatives: bool = True):
        """(A, A', B, B', C, C') of :meth:`theory.model.Model.interior`, or (A, B, C)."""
        nu, g, g1, g2 = self.g0(x, 2 if derivatives else 1)
        nu2 = nu * nu
        ph = nu2 * g
        ph1 = (2.0 * nu) * g + nu2 * g1
        f0, lf01 = self.f0(nu, x)
        rt = np.sqrt(ph)
        ir = 1.0 / rt
        A = self.cA * (ph * rt) / ph1
        B = self.cB * ir
        C = (self.cC * ir) / f0
        if not derivatives:
            return A, B, C
        ph2 = 2.0 * g + (4.0 * nu) * g1 + nu2 * g2
        lp = ph1 / ph
        A1 = A * (1.5 * lp - ph2 / ph1)
        hl = -0.5 * lp
        return A, A1, B, hl * B, C, C * (hl - lf01)

    def point(self, nu):
        """(g0, g0', phi, phi', f0, f0') at an array of boundary values of nu (> 0.4)."""
        x = self.nu_s - nu
        _, g, g1, _ = self.g0(x, 1)
        f0, lf01 = self.f0(nu, x)
        nu2 = nu * nu
        return g, g1, nu2 * g, (2.0 * nu) * g + nu2 * g1, f0, f0 * lf01
