"""The boundary-value problems: boundaries (with the hybrid solve's imposed wall values), the
problem of each case, and the boundary terms of Eqs. 10-12."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from theory.kit.errors import ParameterError
from theory.kit.scene import CASES
from theory.model import Model


@dataclass(frozen=True)
class Boundary:
    """A boundary: ``erodible``, ``bumpy`` (with bumpiness psi) or ``adiabatic``.

    ``adiabatic`` (no slip, no energy flux) is not in the paper; it makes homogeneous simple
    shear a boundary-value problem, which the tests use.

    A bumpy boundary may carry imposed values in place of the paper's conditions (the hybrid
    solve): ``slip``, the speed of the flow relative to the wall at the wall (>= 0, in
    (p/rho)^(1/2)), in place of Eq. 11; ``flux``, the flux of fluctuation energy *into* the flow
    through the wall (positive: the wall is a source, as Q_B of Eq. 12; in p (p/rho)^(1/2)), in
    place of Eq. 12.  Or a wall ``law`` (:mod:`theory.walllaw`) gives both as functions of the
    flow's state at the wall, in place of Eqs. 11-12.
    """

    kind: str
    psi: float | None = None
    slip: float | None = None
    flux: float | None = None
    law: object = None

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
        if self.law is not None:
            if self.kind != "bumpy":
                raise ParameterError("wall_law", self.law, "only a bumpy wall takes a wall law")
            if self.slip is not None or self.flux is not None:
                raise ParameterError("wall_law", self.law, "give a wall law or imposed wall values, not both")
            if not hasattr(self.law, "flux_and_slip"):
                raise ParameterError("wall_law", self.law, "must be a wall-law form with flux_and_slip(model, nu, s)")

    @property
    def conditions(self) -> dict:
        """Which condition fixes the slip and the energy flux at this boundary."""
        if self.kind == "erodible":
            return {"kind": "erodible", "slip": "none (u = 0 at the bed)", "energy_flux": "Eq. 10"}
        if self.kind == "adiabatic":
            return {"kind": "adiabatic", "slip": "none", "energy_flux": "none"}
        if self.law is not None:
            law = f"wall law {getattr(self.law, 'name', type(self.law).__name__)}"
            return {"kind": "bumpy", "slip": law, "energy_flux": law}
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


def make_problem(case: str, U: float, model: Model, psi=None, H=None, wall_slip=None, wall_flux=None,
                 wall_law=None) -> Problem:
    """The problem of a case; ``wall_slip`` and ``wall_flux`` (one number or a (bottom, top)
    pair) impose the slip and the energy flux into the flow at the bumpy wall(s) in place of
    Eqs. 11 and 12 (see :class:`Boundary` for the convention); ``wall_law`` (a form of
    :mod:`theory.walllaw`) gives both at every bumpy wall from the state there."""
    case = case.upper()
    if case not in CASES:
        raise ParameterError("case", case, f"must be one of {', '.join(CASES)}")
    (sb, st), (qb, qt) = _wall_values(case, "wall_slip", wall_slip), _wall_values(case, "wall_flux", wall_flux)
    if case == "EE":
        return Problem(model, Boundary("erodible"), Boundary("erodible"), U)
    if case == "BE":
        return Problem(model, Boundary("erodible"), Boundary("bumpy", psi, st, qt, wall_law), U)
    return Problem(model, Boundary("bumpy", psi, sb, qb, wall_law), Boundary("bumpy", psi, st, qt, wall_law), U, H)


# ---------------------------------------------------------------------- boundary terms
def _flux_and_slip(model: Model, b: Boundary, nu: float, s: float):
    """Energy flux *into the flow* from the boundary and the slip; each as (value, d/dnu, d/ds)."""
    if b.kind == "erodible":
        return model.erodible_flux(nu, s), (0.0, 0.0, 0.0)
    if b.kind == "bumpy":
        if b.law is not None:
            return b.law.flux_and_slip(model, nu, s)
        if b.slip is not None and b.flux is not None:
            return (b.flux, 0.0, 0.0), (b.slip, 0.0, 0.0)
        q, u = model.bumpy_flux(nu, s, b.psi)
        return (q if b.flux is None else (b.flux, 0.0, 0.0)), (u if b.slip is None else (b.slip, 0.0, 0.0))
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


def imposed(problem: Problem) -> bool:
    """Whether a wall value of the problem is imposed, or a wall law holds, in place of Eq. 11 or 12."""
    return any(b.slip is not None or b.flux is not None or b.law is not None for b in (problem.bottom, problem.top))


def _collapse_limit(problem: Problem, case: str) -> dict:
    """The BE band's minimum velocity (of Eqs. 11-12; none when a wall value is imposed)."""
    return be_collapse_limit(problem.model, problem.top.psi) if case == "BE" and not imposed(problem) else {}


def _homogeneous(m: Model, nu):
    """(s/p, shear rate u') of simple shear at nu."""
    ratio, rate = m.simple_shear(nu)
    return float(ratio), float(rate)


def be_collapse_limit(m: Model, psi: float) -> dict:
    """The BE band as delta -> 0: nu -> nu_bed, Q(0) = Q(delta) so Q_B + Q_E = 0 fixes s, and
    U -> u_B(nu_bed, s).  Below this U no BE band exists."""
    import scipy.optimize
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

def _check_U(U):
    if isinstance(U, bool) or not isinstance(U, (int, float, np.floating, np.integer)) or not math.isfinite(U) or U < 0:
        raise ParameterError("U", U, "must be a finite number >= 0")
    return float(U)


def _check_tol(tol):
    if isinstance(tol, bool) or not isinstance(tol, (float, int)) or not (0 < tol < 1e-2):
        raise ParameterError("tol", tol, "must be a number in (0, 1e-2)")
    return float(tol)
