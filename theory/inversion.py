"""Table I inverted: the model functions g0, f2 and f0 measured in a locally homogeneous state.

Used on homogeneous simple-shear runs (:mod:`comparison.ss.fit`) and on the core bins of BB runs
(:mod:`comparison.bb.calibrate_bins`)::

    python -c "from theory.inversion import closures; print(closures(0.58, 0.01, 1, 0.4, 2.0, 0.7, 0.53))"
"""

from __future__ import annotations

import numpy as np

from theory.model import Model


def closures(nu, T, p, s, rate, e: float, epsilon: float) -> dict:
    """Table I inverted in a locally homogeneous state (rho = d = 1): the measured g0, f2, f0
    and f2 ratio (arrays) from nu, T, the normal stress p, the shear stress s and the shear rate::

        g0 = p/(a1 nu^2 T),  f2 = s/(T^(1/2) rate),  f0 = (a3/a1) p T/(s rate^2),
        f2 ratio = (f2/f1)/(a2/a1) = (a1/a2) (s/p) T^(1/2)/rate

    (f0 from s rate = Gamma = f3 T^(3/2)/L, L = f0 rate/T^(1/2), f3 = (a3/a1) f1 with f1 = p/T
    measured, so neither f0 nor the f2 ratio needs a g0 form; a2 is Table I's)."""
    m = Model(e, epsilon, 0.587)
    nu, T, p, s, rate = (np.asarray(a, dtype=float) for a in (nu, T, p, s, rate))
    return {"g0": p / (m.a1 * nu * nu * T), "f2": s / (np.sqrt(T) * rate),
            "f0": (m.a3 / m.a1) * p * T / (s * rate**2),
            "f2_ratio": (m.a1 / m.a2_table) * (s / p) * np.sqrt(T) / rate}
