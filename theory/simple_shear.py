"""Homogeneous simple shear: the local rheology of the theory and its yield stress ratio.

With Q = 0 the energy balance (1) reduces to ``s u' = Gamma``; with Eqs. (2)-(6) this gives,
at volume fraction nu::

    s/p = (f2/f1) (f3/(f0 f2))^(1/3),      I = u' d/(p/rho)^(1/2) = (f3/(f0 f2))^(1/3) / f1^(1/2)

g0 cancels from s/p, so its value at nu = nu_s (where T -> 0 and I -> 0) is finite: the yield
stress ratio, the dotted lines of Figs. 2-4.
"""

from __future__ import annotations

import numpy as np

from .model import Model


def simple_shear(nu, model: Model | None = None, **material) -> dict:
    """s/p, inertial parameter I, temperature T and shear rate at each volume fraction nu."""
    m = model or Model(**material)
    nu = np.asarray(nu, dtype=float)
    ratio, inertial = m.simple_shear(nu)
    with np.errstate(divide="ignore"):
        T = np.where(nu < m.nu_s, 1.0 / m.f1(np.minimum(nu, m.nu_s * (1 - 1e-15))), 0.0)
    return {"nu": nu, "stress_ratio": ratio, "inertial_parameter": inertial, "T": T}


def rheology(n: int = 200, nu_min: float = 0.45, model: Model | None = None, **material) -> dict:
    """The mu(I) curve of the theory: nu from nu_min to nu_s (I = 0, the yield point)."""
    m = model or Model(**material)
    nu = np.linspace(nu_min, m.nu_s, n)
    return simple_shear(nu, model=m)


def yield_stress_ratio(model: Model | None = None, **material) -> float:
    """s/p of simple shear at nu = nu_s."""
    return (model or Model(**material)).yield_stress_ratio()
