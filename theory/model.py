"""Constitutive model of Table I (dense limit of extended kinetic theory), errata applied.

Everything is dimensionless: lengths in d, densities in rho, stresses in p, so T is in p/rho
and velocities in (p/rho)^(1/2).  With ``phi = nu G = nu^2 g0`` every coefficient of Table I is a
constant times ``phi``::

    f1 = a1 phi,   a1 = 2 (1 + e)
    f2 = a2 phi,   a2 = 8 J / (5 sqrt(pi))
    f3 = a3 phi,   a3 = 12 (1 - epsilon^2) / sqrt(pi)
    f4 = a4 phi,   a4 = 4 M / sqrt(pi)

with (errata) ``J = (1+e)/2 + (pi/4)(3e-1)(1+e)^2 / [24 - (1-e)(11-e)]`` and
``M = (1+e)/2 + (9 pi/8)(2e-1)(1+e)^2 / (9 + 7e)``.  ``e`` enters f1, J, M, B and u_B; the
effective restitution ``epsilon`` enters f3, f0, Q_E and Q_B.

The radial distribution function ``g0`` and the correlation-length function ``f0`` are
pluggable *forms*: any object with

* ``g0.derivatives(nu) -> (g0, dg0/dnu, d2g0/dnu2)`` and ``g0.nu_s`` (where it diverges), and
* ``f0.derivatives(nu, model) -> (f0, df0/dnu)``

can replace the paper's :class:`G0Paper` and :class:`F0Paper` (see :func:`as_g0`, :func:`as_f0`
for plain callables).  Calibration fits the parameters of these forms.

f2 is pluggable too: ``f2 = r(nu) a2 phi``, Table I's times the ratio ``r`` of an *f2 form*,
any object with ``f2.ratio(nu, x, model) -> (r, dr/dnu)`` (``x = nu_s - nu``, given exactly
where the caller has it) and a parameter ``scale``.  The forms a model file can name are in
:mod:`theory.f2forms`: F2Scale (a constant; scale 1 is Table I's, the default), F2Power (a ratio
that rises as a power of ``nu_s - nu`` towards jamming) and F2Cutoff (the same with a finite
limit at jamming).  The ratio enters the bulk balances and, through the dissipation length
``L = f0 s a1/(a2 r)``, the boundary fluxes (10) and (12); J in the wall conditions (11)-(12)
and the prefactor of :class:`F0Paper` keep Table I's.  ``Model(..., f2_scale=c)`` is short for
``Model(..., f2=F2Scale(c))``.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from theory.f2forms import F2Scale, as_f2
from theory.fastpath import PaperCoefficients, slip_coefficient
from theory.kit.errors import ParameterError
from theory.kit.numfmt import call_repr
from theory.kit.tomlfile import check_range

SQRT_PI = math.sqrt(math.pi)

#: The erodible bed sits at this fraction of nu_s (Sec. II of the paper).
BED_FRACTION = 0.99
#: The paper's stated slopes d(delta/d)/d(U/(p/rho)^(1/2)) of BE flows (Sec. III, Fig. 3b).
PAPER_BE_SLOPES = (30.0, 45.0)


# ---------------------------------------------------------------------- Table I coefficients
def J_of(e: float) -> float:
    """Viscosity factor J(e), errata form; J(1) = 1 + pi/12."""
    return (1 + e) / 2 + (math.pi / 4) * (3 * e - 1) * (1 + e) ** 2 / (24 - (1 - e) * (11 - e))


def M_of(e: float) -> float:
    """Conductivity factor M(e) as printed (= (1+e)/2 + (9 pi/8)(2e-1)(1+e)^2/(9+7e)); M(1) = 1 + 9 pi/32."""
    return (1 + e) / 2 + (9 * math.pi / 8) * (2 * e - 1) * (1 + e) ** 3 / ((1 + e) * (16 - 7 * (1 - e)))


# ---------------------------------------------------------------------- g0 forms
@dataclass(frozen=True)
class G0Paper:
    """Radial distribution function at contact of Vescovi et al. (2014), as used by the paper.

    ``g0 = f g_CS + (1 - f) 2/(nu_s - nu)`` with the Carnahan-Starling ``g_CS = (2-nu)/(2(1-nu)^3)``
    and ``f = (nu^2 - 0.8 nu + nu_s (0.8 - nu_s)) / (0.8 nu_s - 0.16 - nu_s^2)`` for nu > 0.4,
    ``f = 1`` below (errata).  ``f`` factorises as ``(nu_s - nu)(nu + nu_s - 0.8)/(nu_s - 0.4)^2``.
    """

    nu_s: float = 0.587
    params = ("nu_s",)
    #: where the form is less smooth (f'' jumps at 0.4): spectral convergence is lost across it
    kinks = (0.4,)

    def __post_init__(self):
        if not (0.4 < self.nu_s < 0.64):
            raise ParameterError("nu_s", self.nu_s, "must lie in (0.4, 0.64)")

    def derivatives(self, nu, x=None, order: int = 2):
        """(g0, g0', g0'') at nu; ``x = nu_s - nu`` may be given exactly (near jamming nu_s - nu
        computed from nu loses digits).  ``order=1`` leaves out g0'' (returned as None).

        With ``f = x q/D`` (``q = nu + nu_s - 0.8``, ``D = (nu_s - 0.4)^2``) the singular part is
        ``(1 - f) 2/x = 2/x - 2q/D``, so ``g0 = f g_CS + 2/x - 2q/D``,
        ``g0' = f' g_CS + f g_CS' + 2/x^2 - 2/D`` and ``g0'' = f'' g_CS + 2 f' g_CS' + f g_CS'' + 4/x^3``:
        no cancellation between the two parts as nu -> nu_s.
        """
        if isinstance(nu, float) and x is None:
            vals = self.derivatives(np.array([nu]), order=order)
            return tuple(None if v is None else float(v[0]) for v in vals)
        nu = np.asarray(nu, dtype=float)
        nus = self.nu_s
        if x is None:
            x = nus - nu
        iom = 1.0 / (1.0 - nu)
        iom3 = iom * iom * iom
        gcs = (1.0 - 0.5 * nu) * iom3           # (2 - nu)/(2 (1 - nu)^3)
        gcs1 = (2.5 - nu) * iom3 * iom          # (5 - 2 nu)/(2 (1 - nu)^4)
        rx = 1.0 / x
        Dinv = 1.0 / (nus - 0.4) ** 2
        q = nu + (nus - 0.8)
        f = x * q * Dinv
        f1 = (0.8 - 2.0 * nu) * Dinv
        g = f * gcs + 2.0 * (rx - q * Dinv)
        g1 = f1 * gcs + f * gcs1 + 2.0 * (rx * rx - Dinv)
        g2 = None
        if order >= 2:
            gcs2 = (9.0 - 3.0 * nu) * iom3 * iom * iom  # (9 - 3 nu)/(1 - nu)^5
            g2 = (2.0 * f1) * gcs1 + f * gcs2 - (2.0 * Dinv) * gcs + 4.0 * rx * rx * rx
        if nu.size and nu.min() <= 0.4:  # Carnahan-Starling below 0.4 (errata): f = 1
            dilute = nu <= 0.4
            g = np.where(dilute, gcs, g)
            g1 = np.where(dilute, gcs1, g1)
            if g2 is not None:
                g2 = np.where(dilute, gcs2, g2)
        return g, g1, g2

    def point(self, nu: float):
        """(g0, g0') at one float, the values the boundary conditions need, without numpy."""
        om = 1.0 - nu
        iom3 = 1.0 / (om * om * om)
        gcs, gcs1 = (1.0 - 0.5 * nu) * iom3, (2.5 - nu) * iom3 / om
        if nu <= 0.4:
            return gcs, gcs1
        nus = self.nu_s
        x = nus - nu
        Dinv = 1.0 / (nus - 0.4) ** 2
        q = nu + (nus - 0.8)
        f = x * q * Dinv
        return (f * gcs + 2.0 * (1.0 / x - q * Dinv),
                (0.8 - 2.0 * nu) * Dinv * gcs + f * gcs1 + 2.0 * (1.0 / (x * x) - Dinv))

    def __call__(self, nu):
        return self.derivatives(nu)[0]


# ---------------------------------------------------------------------- f0 forms
@dataclass(frozen=True)
class F0Paper:
    """``f0 = (f2/f3)^(1/2) [coeff (1 - epsilon) (nu - nu_0)/(nu_c - nu) + 1]^exponent``.

    The paper's values are coeff = 26/15, nu_0 = 0.49, nu_c = 0.64, exponent = 3/2; f0 diverges
    at nu_c, the random close packing of frictional spheres.  The prefactor takes Table I's f2
    (``model.a2_table``): a model's f2 form leaves f0 as it is.
    """

    coeff: float = 26.0 / 15.0
    nu_0: float = 0.49
    nu_c: float = 0.64
    exponent: float = 1.5
    params = ("coeff", "nu_0", "nu_c", "exponent")

    def __post_init__(self):
        check_range("coeff", self.coeff, 0.0, None)
        check_range("nu_c", self.nu_c, 0.0, 1.0)
        check_range("nu_0", self.nu_0, 0.0, self.nu_c, lo_open=False)
        check_range("exponent", self.exponent, 0.0, None)

    def bracket(self, nu, epsilon):
        c = self.coeff * (1.0 - epsilon)
        K = 1.0 + c * (nu - self.nu_0) / (self.nu_c - nu)
        K1 = c * (self.nu_c - self.nu_0) / (self.nu_c - nu) ** 2
        return K, K1

    def derivatives(self, nu, model: "Model"):
        if not isinstance(nu, float):
            nu = np.asarray(nu, dtype=float)
        K, K1 = self.bracket(nu, model.epsilon)
        R = math.sqrt(model.a2_table / model.a3)
        if isinstance(K, float):
            Kp = K ** (self.exponent - 1.0)
        else:
            Kp = np.sqrt(K) if self.exponent == 1.5 else K ** (self.exponent - 1.0)
        RKp = R * Kp
        return RKp * K, (self.exponent * K1) * RKp

    def point(self, nu: float, model: "Model"):
        """(f0, f0') at one float, without numpy."""
        c = self.coeff * (1.0 - model.epsilon)
        gap = self.nu_c - nu
        K = 1.0 + c * (nu - self.nu_0) / gap
        RKp = math.sqrt(model.a2_table / model.a3) * K ** (self.exponent - 1.0)
        return RKp * K, self.exponent * c * (self.nu_c - self.nu_0) / (gap * gap) * RKp

    def __call__(self, nu, model: "Model"):
        return self.derivatives(nu, model)[0]


# ---------------------------------------------------------------------- plain callables
_FD_STEP = 1e-5  # relative step of the central differences used for plain callables


@dataclass(frozen=True)
class _CallableG0:
    func: Callable
    nu_s: float
    params = ()

    def derivatives(self, nu):
        nu = np.asarray(nu, dtype=float)
        h = np.minimum(_FD_STEP, 0.1 * (self.nu_s - nu))  # never step across the singularity
        gm, g0, gp = self.func(nu - h), self.func(nu), self.func(nu + h)
        return g0, (gp - gm) / (2 * h), (gp - 2 * g0 + gm) / h**2


@dataclass(frozen=True)
class _CallableF0:
    func: Callable
    params = ()

    def derivatives(self, nu, model):
        nu = np.asarray(nu, dtype=float)
        h = _FD_STEP
        return self.func(nu), (self.func(nu + h) - self.func(nu - h)) / (2 * h)


def as_g0(obj, nu_s: float | None = None):
    """Normalise a g0 given as a form, a plain callable ``g0(nu)`` (needs ``nu_s``), or None."""
    if obj is None:
        return G0Paper(nu_s if nu_s is not None else 0.587)
    if hasattr(obj, "derivatives"):
        if not hasattr(obj, "nu_s"):
            raise ParameterError("g0", obj, "a g0 form needs an attribute nu_s (where it diverges)")
        return obj
    if callable(obj):
        if nu_s is None:
            raise ParameterError("nu_s", None, "must be given with a plain callable g0")
        return _CallableG0(obj, nu_s)
    raise ParameterError("g0", obj, "must be a form with derivatives(nu) or a callable g0(nu)")


def as_f0(obj):
    """Normalise an f0 given as a form, a plain callable ``f0(nu)``, or None (the paper's)."""
    if obj is None:
        return F0Paper()
    if hasattr(obj, "derivatives"):
        return obj
    if callable(obj):
        return _CallableF0(obj)
    raise ParameterError("f0", obj, "must be a form with derivatives(nu, model) or a callable f0(nu)")


def _value(nu):
    """One boundary value as a float; an array of them (a batch of problems) as it is."""
    return nu if isinstance(nu, np.ndarray) and nu.ndim else float(nu)


# ---------------------------------------------------------------------- the model
_TAKES: dict = {}


def _takes(kind, form) -> frozenset:
    """The keywords a g0 form's derivatives take (x, order), once per class of form."""
    if kind not in _TAKES:
        try:
            _TAKES[kind] = frozenset(inspect.signature(form.derivatives).parameters)
        except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
            _TAKES[kind] = frozenset()
    return _TAKES[kind]


def _times_phi(coefficient: str):
    """The method of :class:`Model` for the coefficient of Table I that is ``coefficient`` times
    ``phi`` (``f1 = _times_phi("a1")``)."""
    def f(self, nu):
        return getattr(self, coefficient) * self.phi(nu)[0]

    f.__name__ = f.__qualname__ = "f" + coefficient[1:]
    f.__doc__ = f"``{f.__name__} = {coefficient} phi`` (Table I)."
    return f


class Model:
    """Material (e, epsilon) with the g0, f0 and f2 forms; all Table I functions of nu.

    ``nu_s`` is that of the g0 form (where g0 diverges); the erodible bed is at
    ``nu_bed = 0.99 nu_s``.
    """

    def __init__(self, e: float = 0.7, epsilon: float = 0.53, nu_s: float | None = None, g0=None, f0=None,
                 bed_fraction: float = BED_FRACTION, f2_scale: float = 1.0, f2=None):
        if not (0 < e <= 1):
            raise ParameterError("e", e, "must lie in (0, 1]")
        if not (0 < epsilon <= 1):
            raise ParameterError("epsilon", epsilon, "must lie in (0, 1]")
        self.e = float(e)
        self.epsilon = float(epsilon)
        if nu_s is None and (g0 is None or not hasattr(g0, "derivatives")):
            nu_s = 0.587
        self.g0_form = as_g0(g0, nu_s)
        self.f0_form = as_f0(f0)
        self.nu_s = float(self.g0_form.nu_s)
        if nu_s is not None and not math.isclose(nu_s, self.nu_s, rel_tol=1e-14):
            raise ParameterError("nu_s", nu_s, f"differs from that of the g0 form ({self.nu_s!r}); give one")
        if not (0 < bed_fraction < 1):
            raise ParameterError("bed_fraction", bed_fraction, "must lie in (0, 1)")
        self.bed_fraction = float(bed_fraction)
        self.f2_form = as_f2(f2, f2_scale)
        self._f2_constant = getattr(self.f2_form, "constant", None)
        self.nu_bed = self.bed_fraction * self.nu_s
        self._w_bed = math.log(self.nu_s - self.nu_bed)  # the bed in the solver's unknown w
        self._w_empty = math.log(self.nu_s)  # ... and nu = 0
        self.J = J_of(e)
        self.M = M_of(e)
        self.a1 = 2.0 * (1.0 + e)
        self.a2_table = 8.0 * self.J / (5.0 * SQRT_PI)   # f2 = r a2_table phi, r of the f2 form
        self.a3 = 12.0 * (1.0 - epsilon**2) / SQRT_PI
        self.a4 = 4.0 * self.M / SQRT_PI
        self._cA = self.a1**1.5 / self.a4
        k = 1.0 if self._f2_constant is None else self._f2_constant   # a constant ratio sits in B and C
        self._cB = math.sqrt(self.a1) / (k * self.a2_table)
        self._cC = self.a3 * k * self.a2_table * self.a1**-2.5
        self._g0_takes = _takes(type(self.g0_form), self.g0_form)
        f0 = self.f0_form
        self._fast = (PaperCoefficients(self.nu_s, f0.coeff, f0.nu_0, f0.nu_c, self.epsilon,
                                        math.sqrt(self.a2_table / self.a3), self._cA, self._cB, self._cC)
                      if type(self.g0_form) is G0Paper and type(f0) is F0Paper and f0.exponent == 1.5
                      and self._f2_constant is not None else None)  # the paper's forms: few operations
        self._bumpy_cache: dict = {}

    def __repr__(self):
        f2 = {} if self.f2_form == F2Scale() else {"f2": self.f2_form}   # the default form not shown
        return call_repr("Model", e=self.e, epsilon=self.epsilon, nu_s=self.nu_s, g0=self.g0_form, f0=self.f0_form,
                         bed_fraction=self.bed_fraction, **f2)

    @property
    def f2_scale(self) -> float:
        """The f2 form's ``scale`` (for :class:`F2Scale` the whole ratio to Table I's f2)."""
        return float(self.f2_form.scale)

    def replace(self, **changes) -> "Model":
        """A copy with some of e, epsilon, nu_s, g0, f0, bed_fraction, f2 (or f2_scale) changed (a
        new nu_s rebuilds the paper's g0 form)."""
        kw = {"e": self.e, "epsilon": self.epsilon, "nu_s": self.nu_s, "g0": self.g0_form,
              "f0": self.f0_form, "bed_fraction": self.bed_fraction, "f2": self.f2_form}
        if "nu_s" in changes and "g0" not in changes:
            kw["g0"] = None
        if "f2_scale" in changes and "f2" not in changes:
            kw["f2"] = None
        kw.update(changes)
        return Model(**kw)

    # --- Table I -----------------------------------------------------------------
    def g0(self, nu):
        return self.g0_form.derivatives(nu)[0]

    def f0(self, nu):
        return self.f0_form.derivatives(nu, self)[0]

    def phi(self, nu, x=None, order: int = 2):
        """``phi = nu^2 g0`` and its first two derivatives (``x = nu_s - nu`` if known exactly);
        ``order=1`` leaves out phi'' (None)."""
        nu = np.asarray(nu, dtype=float)
        g, g1, g2 = self._g0(nu, x, order)
        nu2 = nu * nu
        ph1 = (2.0 * nu) * g + nu2 * g1
        ph2 = None if order < 2 else 2.0 * g + (4.0 * nu) * g1 + nu2 * g2
        return nu2 * g, ph1, ph2

    f1 = _times_phi("a1")
    f3 = _times_phi("a3")
    f4 = _times_phi("a4")

    def f2_ratio(self, nu, x=None):
        """``(r, dr/dnu)`` of the f2 form at nu (``x = nu_s - nu`` if known exactly)."""
        return self.f2_form.ratio(nu, x, self)

    def f2(self, nu, x=None):
        """``f2 = r a2 phi``: Table I's ``a2 phi`` times the f2 form's ratio r."""
        return self.a2_table * self.f2_ratio(nu, x)[0] * self.phi(nu, x, order=1)[0]

    def _f2_log(self, nu, x):
        """(r, d ln r/dnu) for the interior: (None, 0.0) when r is a constant (held in B and C)."""
        if self._f2_constant is not None:
            return None, 0.0
        r, r1 = self.f2_ratio(nu, x)
        return r, r1 / r

    def temperature(self, nu):
        """T = p/(rho f1), in p/rho."""
        return 1.0 / self.f1(nu)

    # --- the ODE right-hand sides ------------------------------------------------------
    def _g0(self, nu, x, order):
        """(g0, g0', g0'' or None), passing x and order to forms that take them."""
        takes = self._g0_takes
        if "x" in takes and "order" in takes:
            return self.g0_form.derivatives(nu, x=x, order=order)
        if "x" in takes and x is not None:
            return self.g0_form.derivatives(nu, x=x)
        return self.g0_form.derivatives(nu)

    def interior(self, nu, x=None):
        """Functions of nu alone that make up the ODEs, with their nu-derivatives.

        With ``T = 1/f1`` (Eq. 2) the system (7)-(9) reads ``nu' = Q A``, ``u' = s B`` and
        ``Q' = s^2 B - C/s``; returns ``(A, A', B, B', C, C')``.
        """
        fast = self._fast
        if fast is not None and x is not None and fast.applies(x):
            return fast.interior(x)
        ph, ph1, ph2 = self.phi(nu, x)
        f0, f01 = self.f0_form.derivatives(nu, self)
        r, lr1 = self._f2_log(nu, x)
        A, B, C, lp = self._abc(ph, ph1, f0, r)
        A1 = A * (1.5 * lp - ph2 / ph1)
        B1 = (-0.5 * lp - lr1) * B
        C1 = C * (-0.5 * lp - f01 / f0 + lr1)
        return A, A1, B, B1, C, C1

    def interior_values(self, nu, x=None):
        """``(A, B, C)`` of :meth:`interior` without the derivatives (cheaper)."""
        fast = self._fast
        if fast is not None and x is not None and fast.applies(x):
            return fast.interior(x, derivatives=False)
        ph, ph1, _ = self.phi(nu, x, order=1)
        f0 = self.f0_form.derivatives(nu, self)[0]
        return self._abc(ph, ph1, f0, self._f2_log(nu, x)[0])[:3]

    def _abc(self, ph, ph1, f0, r=None):
        """A, B, C and phi'/phi; ``r`` the f2 ratio where it depends on nu (None: a constant,
        already in the coefficients)."""
        rt = np.sqrt(ph)
        ir = 1.0 / rt
        A = self._cA * (ph * rt) / ph1   # a1^(3/2) phi^(3/2)/(a4 phi')
        B = self._cB * ir                # a1^(1/2)/(a2 r phi^(1/2))
        C = (self._cC * ir) / f0         # a3 a2 r a1^(-5/2)/(phi^(1/2) f0)
        if r is not None:
            B = B / r
            C = C * r
        return A, B, C, ph1 / ph

    # --- simple shear ---------------------------------------------------------------
    def simple_shear(self, nu, x=None):
        """Homogeneous simple shear at volume fraction nu: ``(s/p, I)`` (``x = nu_s - nu`` if known
        exactly).

        With Q = 0, ``s u' = Gamma`` gives ``s/p = (f2/f1)(f3/(f0 f2))^(1/3)`` and the inertial
        parameter ``I = u' d/(p/rho)^(1/2) = (f3/(f0 f2))^(1/3) / f1^(1/2)``.  With
        ``f2 = r a2 phi`` that is ``s/p = (a2/a1)(a3/(a2 f0))^(1/3) r^(2/3)``: g0 cancels, so s/p
        at nu_s (the yield stress ratio) is finite where r is (not for :class:`F2Power`).
        """
        nu = np.asarray(nu, dtype=float)
        if x is None:
            x = self.nu_s - nu
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.asarray(self.f2_ratio(nu, x)[0], dtype=float)
            base = np.cbrt(self.a3 / (self.a2_table * self.f0(nu)))
            cr = np.cbrt(r)
            mu = self.a2_table / self.a1 * base * (cr * cr)
            below = nu < self.nu_s
            inertial = np.where(below, base / cr / np.sqrt(self.f1(np.where(below, nu, 0.5))), 0.0)  # T -> 0 at nu_s
        return mu, inertial

    def yield_stress_ratio(self) -> float:
        """s/p of simple shear at nu = nu_s (where g0 diverges and T -> 0); inf where the f2 form
        diverges there (:class:`F2Power` with exponent > 0)."""
        mu = self.simple_shear(np.array([self.nu_s]), np.array([0.0]))[0]
        return float(mu[0])

    # --- boundary conditions -----------------------------------------------------------
    def _point(self, nu):
        """(g0, g0', phi, phi', f0, f0') at boundary values of nu: floats for one value (without
        numpy), arrays for an array of them (one boundary of a batch of problems)."""
        if isinstance(nu, np.ndarray) and nu.ndim:
            fast = self._fast
            if fast is not None and fast.applies(fast.nu_s - nu):
                return fast.point(nu)
            g, g1, _ = self._g0(nu, None, 1)
            f0, f01 = self.f0_form.derivatives(nu, self)
        else:
            nu = float(nu)
            gp, fp = getattr(self.g0_form, "point", None), getattr(self.f0_form, "point", None)
            g, g1 = gp(nu) if gp is not None else self.g0_form.derivatives(nu)[:2]
            f0, f01 = fp(nu, self) if fp is not None else self.f0_form.derivatives(nu, self)
            g, g1, f0, f01 = float(g), float(g1), float(f0), float(f01)
        return g, g1, nu * nu * g, 2 * nu * g + nu * nu * g1, f0, f01

    def _f2_point(self, nu):
        """(r, d ln r/dnu) of the f2 form at boundary values of nu (floats for one value)."""
        if self._f2_constant is not None:
            return self._f2_constant, 0.0
        if isinstance(nu, np.ndarray) and nu.ndim:
            r, r1 = self.f2_ratio(nu)
            return r, r1 / r
        r, r1 = self.f2_ratio(np.array([float(nu)]))
        return float(r[0]), float(r1[0] / r[0])

    def erodible_flux(self, nu, s):
        """Q_E of Eq. (10) with d/L: ``-2 p T^(1/2) [3 M (1 - epsilon) d/(pi L)]^(1/2)``.

        ``L = f0 u' d^2/T^(1/2)`` with ``u' = s/(f2 T^(1/2))`` gives ``L = f0 s a1/(a2 r)``.
        Returns ``(Q_E, dQ_E/dnu, dQ_E/ds)``.
        """
        _, _, ph, ph1, f0, f01 = self._point(nu)
        r, lr1 = self._f2_point(nu)
        L = f0 * s * self.a1 / (self.a2_table * r)
        q = -2.0 * (3.0 * self.M * (1.0 - self.epsilon) / (math.pi * L * self.a1 * ph)) ** 0.5
        return q, q * (-0.5 * ph1 / ph - 0.5 * f01 / f0 + 0.5 * lr1), -0.5 * q / s

    def bumpy_constants(self, psi: float):
        """The psi-dependent constants of Eqs. (11)-(12), computed without cancellation."""
        cached = self._bumpy_cache.get(psi)
        if cached is None:
            half = math.sin(psi / 2.0)
            one_minus_cos = 2.0 * half * half
            cos = math.cos(psi)
            D = (2.0 / 3.0) * one_minus_cos * (2.0 + cos) / (1.0 + cos)  # errata bracket
            k1 = 5.0 * (1.0 + self.e) / (2.0**2.5 * self.J)
            k2 = 5.0 * (1.0 + self.e) / (2.0**1.5 * self.J)
            kq = 2.0**1.5 / ((1.0 + cos) * SQRT_PI)  # 2^(3/2) (1 - cos) csc^2 / sqrt(pi)
            cached = self._bumpy_cache[psi] = (D, k1, k2, kq, math.sin(psi) ** 2)
        return cached

    def _slip(self, nu, s, psi, point):
        D, k1, k2, _, sin2 = self.bumpy_constants(psi)
        g, g1, ph, ph1, _, _ = point
        coef, coef1 = slip_coefficient(nu, g, g1, D, k1, k2, sin2)
        base = math.sqrt(math.pi / 2.0) * s / (self.a1 * ph) ** 0.5
        uB = coef * base
        return uB, base * (coef1 - 0.5 * coef * ph1 / ph), uB / s

    def bumpy_slip(self, nu, s, psi):
        """Slip velocity u_B of Eq. (11) (errata): returns ``(u_B, du_B/dnu, du_B/ds)``."""
        return self._slip(_value(nu), s, psi, self._point(nu))

    def bumpy_flux(self, nu, s, psi):
        """Q_B of Eq. (12) with d/L: returns ``(Q_B, dQ_B/dnu, dQ_B/ds)`` and u_B's triple."""
        kq = self.bumpy_constants(psi)[3]
        point = self._point(nu)
        uB, duB, duBs = self._slip(_value(nu), s, psi, point)
        _, _, ph, ph1, f0, f01 = point
        r, lr1 = self._f2_point(nu)
        L = f0 * s * self.a1 / (self.a2_table * r)
        diss = kq * (1.0 - self.epsilon) / ((self.a1 * ph) ** 0.5 * L)
        q = s * uB - diss
        dq_nu = s * duB - diss * (-0.5 * ph1 / ph - f01 / f0 + lr1)
        dq_s = uB + s * duBs + diss / s
        return (q, dq_nu, dq_s), (uB, duB, duBs)
