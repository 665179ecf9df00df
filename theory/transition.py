"""The transition from shearing between two bumpy walls (BB) to two BE bands (Fig. 6).

At fixed hold-up H, lowering U along the BB branch raises the volume fraction at the centre.
When it reaches the erodible-bed value ``nu_bed = 0.99 nu_s`` (the criterion this code uses,
consistent with the bed of the BE problem; the paper's text says nu_s, which the BB centre
only approaches as U -> 0), the gap splits into a central erodible bed of thickness Delta and
two symmetric BE bands, each sheared at U/2, with::

    H = 2 (6/pi) int_0^delta nu dy + (6/pi) nu_bed Delta          (bed at nu_bed, not nu_s)

Raising U along this branch thins the bed until Delta = 0 (``U_fill``), where the flow becomes
BB again.  When each band is thinner than one diameter (``U < U_ri``) the force chains of the
bed reach the walls and the stress ratio no longer depends on U (rate-independent plateau,
taken at the value where delta = 1).  ``U_split`` and ``U_fill`` need not coincide: between them
both branches exist (hysteresis), and both are reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from theory.kit.errors import SolverError
from theory.solver import Solution, solve, sweep


def _centre(sol: Solution) -> float:
    return float(sol.profile([0.5 * sol.thickness])["nu"][0])


def _holdup(sol: Solution) -> float:
    """(6/pi) int_0^delta nu dy of one band."""
    return 6.0 / math.pi * sol.integral(sol.nu)


@dataclass
class Transition:
    """Both branches of Fig. 6 and the velocities that bound them (all in (p/rho)^(1/2))."""

    H: float
    params: dict
    U: np.ndarray
    bb_stress_ratio: np.ndarray        # BB branch (nan where the BB centre is above nu_bed)
    bb_centre: np.ndarray              # nu at y = delta/2 on the BB branch
    be_stress_ratio: np.ndarray        # two BE bands and a bed (nan where Delta < 0 or no band)
    be_thickness: np.ndarray           # delta of each band
    bed_thickness: np.ndarray          # Delta
    U_split: float                     # BB centre reaches nu_bed
    U_fill: float                      # Delta = 0 on the BE branch
    U_ri: float                        # band thickness = 1 d (below: rate-independent)
    plateau: float                     # s/p of the rate-independent regime
    nu_bed: float
    notes: list = field(default_factory=list)

    def composite(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s/p along U on the path of increasing U: plateau, two BE bands up to U_fill, then BB.

        Returns (U, s/p, regime) with regime 0 = rate-independent, 1 = BE bands, 2 = BB."""
        U = self.U
        regime = np.where(U < self.U_ri, 0, np.where(U <= self.U_fill, 1, 2))
        ratio = np.where(regime == 0, self.plateau, np.where(regime == 1, self.be_stress_ratio, self.bb_stress_ratio))
        return U, ratio, regime


def transition(H: float = 10.0, U_values=None, *, psi: float | None = None, e: float | None = None,
               epsilon: float | None = None, nu_s: float | None = None, tol: float = 1e-10) -> Transition:
    """Compute both branches of the BB -> BE transition at hold-up H."""
    U = np.geomspace(0.05, 10.0, 60) if U_values is None else np.asarray(U_values, dtype=float)
    mat = {"e": e, "epsilon": epsilon, "nu_s": nu_s, "psi": psi}
    bb = sweep("BB", U, H=H, tol=tol, **mat)
    be = sweep("BE", U / 2, tol=tol, **mat)
    if not any(s.converged for s in bb):
        raise SolverError("no_solution", f"no BB solution at H = {H} on the U grid")
    model = bb[next(i for i, s in enumerate(bb) if s.converged)]._problem.model
    nu_bed = model.nu_bed
    params = dict(bb[0].params)
    centre = np.array([_centre(s) if s.converged else math.nan for s in bb])
    band = np.array([_holdup(s) if s.converged else math.nan for s in be])
    delta_be = np.array([s.thickness if s.converged else math.nan for s in be])
    bed = (H - 2.0 * band) / (6.0 / math.pi * nu_bed)
    notes = []

    def crossing(values, target, case, speed, guesses, quantity, missing):
        """U where ``quantity`` of the solution crosses ``target``: bracketed on the grid by the
        first sign change of ``values - target``, refined by brentq on fresh solves of ``case`` at
        ``speed * U`` started from the grid solution ``guesses(i)``.  Returns (U, a function
        that solves there), or (nan, None) without a crossing on the grid."""
        import scipy.optimize
        f = values - target
        i = next((k for k in range(len(U) - 1) if np.isfinite(f[k]) and np.isfinite(f[k + 1])
                  and f[k] * f[k + 1] <= 0), None)
        if i is None:
            notes.append(missing)
            return math.nan, None
        kw = {"H": H} if case == "BB" else {}

        def at(u):
            return solve(case, u * speed, tol=tol, guess=guesses(i), **kw, **mat)

        def fun(u):
            s = at(u)
            return quantity(s) - target if s.converged else math.nan

        return scipy.optimize.brentq(fun, U[i], U[i + 1], xtol=1e-12, rtol=1e-12), at

    U_split, _ = crossing(centre, nu_bed, "BB", 1.0, lambda i: bb[i], _centre,
                          "the BB centre does not cross nu_bed on the U grid")
    U_fill, _ = crossing(2.0 * band, H, "BE", 0.5, lambda i: be[i], lambda s: 2.0 * _holdup(s),
                         "the two BE bands do not fill H on the U grid")
    U_ri, ri_at = crossing(delta_be, 1.0, "BE", 0.5, lambda i: be[i + 1], lambda s: s.thickness,
                           "no BE band of thickness 1 d on the U grid")
    plateau = ri_at(U_ri).stress_ratio if ri_at is not None else math.nan

    bb_ratio = np.array([s.stress_ratio if s.converged else math.nan for s in bb])
    bb_ratio = np.where(centre <= nu_bed, bb_ratio, math.nan)
    be_ratio = np.array([s.stress_ratio if s.converged else math.nan for s in be])
    be_ratio = np.where(bed >= 0, be_ratio, math.nan)
    if math.isfinite(U_split) and math.isfinite(U_fill) and not math.isclose(U_split, U_fill, rel_tol=1e-3):
        notes.append(f"U_split = {U_split:.4g} (BB centre at nu_bed) and U_fill = {U_fill:.4g} (bed thickness 0) "
                     f"differ: both branches exist in between")
    return Transition(H=H, params=params, U=U, bb_stress_ratio=bb_ratio, bb_centre=centre,
                      be_stress_ratio=be_ratio, be_thickness=delta_be, bed_thickness=bed, U_split=U_split,
                      U_fill=U_fill, U_ri=U_ri, plateau=plateau, nu_bed=nu_bed, notes=notes)
