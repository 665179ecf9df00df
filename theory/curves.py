"""s/p and delta/d against U: the theory curve that the figures set DEM runs beside.

One builder for every figure (``shearband compare``, a validate folder's ``sweep.png``,
``shearband gather``): :func:`u_grid` spans the runs' U values, :func:`against_u` keeps the
converged solutions of :func:`theory.sweep` along it.
"""

from __future__ import annotations

import numpy as np

from theory.solver import sweep

#: Points of a curve, and its span around the runs' U values (factors of the smallest and the
#: largest U), with the least lower and upper ends.
POINTS = 25
SPAN = (0.5, 1.5)
FLOOR = (0.05, 0.1)


def u_grid(Us, *, n: int = POINTS, span=SPAN, floor=FLOOR) -> np.ndarray:
    """``n`` geometrically spaced U from ``max(span[0] min(Us), floor[0])`` to
    ``max(span[1] max(Us), floor[1])``."""
    Us = [float(u) for u in Us]
    return np.geomspace(max(min(Us) * span[0], floor[0]), max(max(Us) * span[1], floor[1]), n)


def against_u(case: str, U, **params) -> dict:
    """The converged solutions of ``theory.sweep(case, U, **params)`` as lists ``U``,
    ``stress_ratio``, ``thickness`` (empty when none converged)."""

    sols = [s for s in sweep(case, [float(u) for u in U], **params) if s.converged]
    return {"U": [s.U for s in sols], "stress_ratio": [s.stress_ratio for s in sols],
            "thickness": [s.thickness for s in sols]}
