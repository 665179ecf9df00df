"""Homogeneous simple shear: the local rheology of the theory and its yield stress ratio.

With Q = 0 the energy balance (1) reduces to ``s u' = Gamma``; with Eqs. (2)-(6) this gives,
at volume fraction nu::

    s/p = (f2/f1) (f3/(f0 f2))^(1/3),      I = u' d/(p/rho)^(1/2) = (f3/(f0 f2))^(1/3) / f1^(1/2)

g0 cancels from s/p, so its value at nu = nu_s (where T -> 0 and I -> 0) is finite: the yield
stress ratio, the dotted lines of Figs. 2-4.  With an f2 form that diverges at nu_s
(:class:`~theory.model.F2Power`) s/p grows without bound as I -> 0 and there is no yield
stress ratio (:func:`yield_stress_ratio` returns inf).

:func:`at_inertial` inverts ``I(nu)``: the homogeneous state at a given inertial number, which
is what a DEM run at fixed pressure and shear rate measures (``nu(I)``, ``s/p(I)``, ``T(I)``).
"""

from __future__ import annotations

import math

import numpy as np

from theory.kit.errors import ParameterError, SolverError
from theory.model import Model

#: The inversion of I(nu) searches nu_s - nu between these (a grid in its logarithm, then brentq).
GAP_MAX_NU = 0.05        # lowest volume fraction searched
GAP_MIN_REL = 1e-14      # closest approach to nu_s, relative to nu_s
GRID = 400


def simple_shear(nu, model: Model | None = None, **material) -> dict:
    """s/p, inertial parameter I, temperature T and shear rate at each volume fraction nu."""
    m = model or Model(**material)
    nu = np.asarray(nu, dtype=float)
    ratio, inertial = m.simple_shear(nu)
    with np.errstate(divide="ignore"):
        T = np.where(nu < m.nu_s, 1.0 / m.f1(np.minimum(nu, m.nu_s * (1 - 1e-15))), 0.0)
    return {"nu": nu, "stress_ratio": ratio, "inertial_parameter": inertial, "T": T}


def _log_inertial(m: Model, x):
    """ln I at nu = nu_s - x (x > 0), NaN where the forms are not positive."""
    nu = m.nu_s - x
    with np.errstate(all="ignore"):
        f0 = m.f0(nu)
        f1 = m.a1 * m.phi(nu, x, order=1)[0]
        f2 = m.a2_table * m.f2_ratio(nu, x)[0]    # f2 / phi
        val = np.cbrt(m.a3 / (f2 * f0)) / np.sqrt(f1)
        return np.where((f0 > 0) & (f1 > 0) & (f2 > 0), np.log(val), np.nan)


def at_inertial(I, model: Model | None = None, **material) -> dict:
    """The homogeneous state at each inertial number I = u' d/(p/rho)^(1/2) > 0.

    Returns arrays ``I``, ``nu``, ``stress_ratio`` (s/p), ``temperature`` (T in p/rho) and
    ``shear_rate`` (u' in (p/rho)^(1/2)/d, equal to I at this pressure).  Where I(nu) takes the
    value more than once in (GAP_MAX_NU, nu_s) the densest root is taken (I falls to 0 at nu_s).
    """
    from scipy.optimize import brentq

    m = model or Model(**material)
    I = np.atleast_1d(np.asarray(I, dtype=float))
    if I.size == 0 or not np.all(np.isfinite(I) & (I > 0)):
        raise ParameterError("I", I.tolist(), "must be finite numbers > 0")
    lx = np.linspace(math.log(m.nu_s * GAP_MIN_REL), math.log(m.nu_s - GAP_MAX_NU), GRID)
    lI = _log_inertial(m, np.exp(lx))
    x = np.empty_like(I)
    for k, target in enumerate(np.log(I)):
        g = lI - target
        ok = np.isfinite(g)
        idx = np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(g[:-1]) != np.sign(g[1:])))
        if idx.size == 0:
            if not np.any(np.isfinite(lI)):
                raise SolverError("no_solution", "the forms of this model are not positive anywhere in "
                                  f"({GAP_MAX_NU:g}, nu_s): no homogeneous shear")
            lo, hi = np.nanmin(lI), np.nanmax(lI)
            raise SolverError("no_solution", f"I = {I[k]:g} outside the range of homogeneous shear of this model "
                              f"({math.exp(lo):.3g} .. {math.exp(hi):.3g} for nu in ({GAP_MAX_NU:g}, nu_s))")
        i = int(idx[0])  # densest bracket (x grows along lx)

        def h(t, target=target):
            return float(_log_inertial(m, np.array([math.exp(t)]))[0]) - target

        t = brentq(h, lx[i], lx[i + 1], xtol=1e-14, rtol=1e-14)
        x[k] = math.exp(t)
    nu = m.nu_s - x
    ratio = m.simple_shear(nu, x)[0]
    T = 1.0 / (m.a1 * m.phi(nu, x, order=1)[0])  # x exact: no digits lost next to nu_s
    return {"I": I, "nu": nu, "stress_ratio": np.asarray(ratio, dtype=float), "temperature": T, "shear_rate": I.copy()}


def rheology(n: int = 200, nu_min: float = 0.45, model: Model | None = None, **material) -> dict:
    """The mu(I) curve of the theory: nu from nu_min to nu_s (I = 0, the yield point)."""
    m = model or Model(**material)
    nu = np.linspace(nu_min, m.nu_s, n)
    return simple_shear(nu, model=m)


def yield_stress_ratio(model: Model | None = None, **material) -> float:
    """s/p of simple shear at nu = nu_s (inf where the f2 form diverges there)."""
    return (model or Model(**material)).yield_stress_ratio()
