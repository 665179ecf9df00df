"""The f2 forms: f2 = r(nu) a2 phi with a2 of Table I (``theory.model``), r the form's ratio.

Every form has one signature, ``ratio(nu, x, model) -> (r, dr/dnu)`` (x = nu_s - nu given
exactly where the solver knows it, ``model.nu_s`` that of the g0 form), a ``scale`` and
``constant`` (the ratio where it does not depend on nu, else None); calibration fits their
parameters (``comparison.ss.fit``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from theory.kit.errors import ParameterError
from theory.kit.tomlfile import check_range

#: largest exponent an f2 form accepts (a ratio rising faster than (nu_s - nu)^-2 is no closure)
F2_EXPONENT_MAX = 2.0


@dataclass(frozen=True)
class F2Scale:
    """``f2 = scale a2 phi``: Table I's f2 times a constant (scale 1: Table I's, the default).

    A constant factor of the viscosity, such as a friction correction of J, is an F2Scale value.
    """

    scale: float = 1.0
    params = ("scale",)

    def __post_init__(self):
        check_range("scale", self.scale, 0.0, None)

    @property
    def constant(self):
        """The ratio where it does not depend on nu (here always), else None."""
        return float(self.scale)

    def ratio(self, nu, x=None, model=None):
        """``(r, dr/dnu)`` with ``f2 = r a2 phi``."""
        if isinstance(nu, np.ndarray) and nu.ndim:
            return np.full(nu.shape, float(self.scale)), np.zeros(nu.shape)
        return float(self.scale), 0.0


def _parameter(default: float, **allowed):
    """A parameter of a power form: a dataclass field with its default and the range it must lie
    in (the keywords of :func:`theory.kit.tomlfile.check_range`), checked on construction."""
    return field(default=default, metadata={"allowed": allowed})


@dataclass(frozen=True)
class _PowerForm:
    """What the power forms share: scale and exponent, the check of every parameter against its
    range (in field order) and the ratio's constant."""

    scale: float = _parameter(1.0, lo=0.0)
    exponent: float = _parameter(0.0, lo=0.0, hi=F2_EXPONENT_MAX, lo_open=False)

    def __post_init__(self):
        for f in fields(self):
            check_range(f.name, getattr(self, f.name), **f.metadata["allowed"])

    @property
    def constant(self):
        """The ratio where it does not depend on nu (exponent 0 and no kinetic part), else None."""
        return float(self.scale) if self.exponent == 0 and getattr(self, "kinetic", 0.0) == 0 else None


@dataclass(frozen=True)
class F2Power(_PowerForm):
    """``f2 = scale (1 - nu/nu_s)^(-exponent) a2 phi``, with nu_s that of the model's g0 form.

    The ratio to Table I's rises towards jamming; ``ln r = ln scale - exponent ln((nu_s - nu)/nu_s)``
    is linear in the solver's variable ``w = ln(nu_s - nu)``, so the form is smooth up to
    jamming.  ``exponent = 0`` is ``F2Scale(scale)``.  For ``exponent > 0`` r diverges at
    nu_s, and with it s/p of simple shear (as r^(2/3)): the model has no finite yield stress
    ratio (:meth:`Model.yield_stress_ratio` returns inf).
    """

    params = ("scale", "exponent")

    def ratio(self, nu, x, model):
        """``(r, dr/dnu)``; ``dr/dnu = exponent r/(nu_s - nu)``."""
        return _power_ratio(self.scale, self.exponent, 0.0, nu, x, model.nu_s)


@dataclass(frozen=True)
class F2Cutoff(_PowerForm):
    """``f2 = scale ((nu_s - nu + cutoff)/(nu_s + cutoff))^(-exponent) a2 phi``: :class:`F2Power`
    with a finite limit at jamming, ``scale (1 + nu_s/cutoff)^exponent`` (and so a finite yield
    stress ratio); ``cutoff -> 0`` is F2Power, ``exponent = 0`` F2Scale.  ``r = scale`` at nu = 0.
    """

    cutoff: float = _parameter(0.01, lo=0.0, hi=1.0)
    params = ("scale", "exponent", "cutoff")

    def ratio(self, nu, x, model):
        """``(r, dr/dnu)``; ``dr/dnu = exponent r/(nu_s - nu + cutoff)``."""
        return _power_ratio(self.scale, self.exponent, self.cutoff, nu, x, model.nu_s)


#: largest kinetic coefficient an F2Kinetic form accepts (at nu g0 = 1, the dilute end, it would
#: multiply Table I's f2 by 51)
F2_KINETIC_MAX = 50.0


@dataclass(frozen=True)
class F2Kinetic(_PowerForm):
    """``f2 = scale (1 - nu/nu_s)^(-exponent) (1 + kinetic/(nu g0)) a2 phi``: :class:`F2Power`
    times a kinetic part.  Table I's f2 is the collisional viscosity of a dense flow; the full
    viscosity of Lun et al. (1984, J. Fluid Mech. 140, 223) adds a kinetic (streaming) part
    whose ratio to the collisional one falls as 1/(nu g0), so that the ratio to Table I's can
    rise again on the dilute side (where a frictional flow's does in homogeneous shear:
    python benchmarks/f2_forms.py).  ``kinetic = 0`` is F2Power; g0 is the model's own form.
    """

    kinetic: float = _parameter(0.0, lo=0.0, hi=F2_KINETIC_MAX, lo_open=False)
    params = ("scale", "exponent", "kinetic")

    def ratio(self, nu, x, model):
        """``(r, dr/dnu)``: the power part's times ``k = 1 + kinetic/(nu g0)``, with
        ``dk/dnu = -kinetic (g0 + nu g0')/(nu g0)^2``."""
        r, dr = _power_ratio(self.scale, self.exponent, 0.0, nu, x, model.nu_s)
        if self.kinetic == 0:
            return r, dr
        scalar = not (isinstance(nu, np.ndarray) and nu.ndim)
        nu_a = np.atleast_1d(np.asarray(nu, dtype=float))
        x_a = None if x is None else np.atleast_1d(np.asarray(x, dtype=float))
        g, g1, _ = model._g0(nu_a, x_a, 1)
        q = nu_a * g
        k = 1.0 + self.kinetic / q
        dk = -self.kinetic * (g + nu_a * g1) / (q * q)
        out, dout = r * k, dr * k + r * dk
        return (float(out[0]), float(dout[0])) if scalar else (out, dout)


def _power_ratio(scale, exponent, cutoff, nu, x, nus):
    """``r = scale ((nu_s - nu + cutoff)/(nu_s + cutoff))^(-exponent)`` and ``dr/dnu =
    exponent r/(nu_s - nu + cutoff)`` (x = nu_s - nu when known exactly); a constant for exponent 0."""
    if exponent == 0:
        return F2Scale(scale).ratio(nu)
    x = nus - np.asarray(nu, dtype=float) if x is None else np.asarray(x, dtype=float)
    xc = x + cutoff
    with np.errstate(divide="ignore"):
        r = scale * np.power(xc / (nus + cutoff), -exponent)
        return r, (exponent / xc) * r


def as_f2(obj, f2_scale: float = 1.0):
    """Normalise an f2 form: a form with ``ratio(nu, x, model)``, or None (``F2Scale(f2_scale)``)."""
    if obj is None:
        if isinstance(f2_scale, bool) or not isinstance(f2_scale, (int, float)) or not (0 < f2_scale < math.inf):
            raise ParameterError("f2_scale", f2_scale, "must be a finite number > 0")
        return F2Scale(float(f2_scale))
    if f2_scale != 1.0:
        raise ParameterError("f2_scale", f2_scale, "give either an f2 form or f2_scale, not both")
    if not hasattr(obj, "ratio") or not hasattr(obj, "scale"):
        raise ParameterError("f2", obj, "must be an f2 form with ratio(nu, x, model) and a scale (F2Scale, F2Power, "
                             "F2Cutoff, F2Kinetic)")
    return obj
