"""Wall laws: the slip and the fluctuation-energy flux at a bumpy wall as functions of the state
of the flow beside it, in place of Eqs. 11-12.

A wall law is fitted from the walls blocks of BB runs (``shearband calibrate ... --walls``,
:mod:`comparison.bb.walllaw`) for one *wall build*: how the wall is made (layout, psi and its
convention, the friction of flow-wall contacts, the friction of the flow).  It holds for that
build only; a scene of another build is solved with Eqs. 11-12.

Every form has one signature, ``flux_and_slip(model, nu, s) -> ((Q, dQ/dnu, dQ/ds), (u, du/dnu,
du/ds))``, the same triples the paper's bumpy boundary gives (``theory.problem``), so the law is a
condition inside the Newton system with its exact Jacobian, evaluated at the solution's own
state at the wall: ``nu`` there, ``T = p/(rho f1(nu))`` (Eq. 2, p = 1) and the shear stress s.

:class:`PowerLawWall` (dimensionless in d, rho, p)::

    u_slip = a_u T^b_u              the speed of the flow relative to the wall
    D_wall = a_D T^b_D              the rate of dissipation in flow-wall collisions, per unit area
    Q      = s u_slip - D_wall      the flux of fluctuation energy into the flow (Q_B's sign)

With the exponents at their defaults, b_D = 1/2 is the kinetic scaling of a collisional
dissipation at fixed pressure (collision rate times energy lost per collision, n g0 T^(3/2),
with p = n nu g0 T fixed), and b_u = 1 the regularity the DEM walls show (slip over the first
layer's T nearly constant across hold-ups); a fit frees an exponent only where the data demand it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from theory.kit.errors import ParameterError

#: What defines a wall build: the keys of :meth:`WallBuild.of_scene`.
BUILD_KEYS = ("wall_layout", "psi", "psi_convention", "mu_wall", "mu")
#: psi and frictions of two builds are the same within this (radians, friction coefficients)
BUILD_TOLERANCE = 1e-9


def wall_build(scene) -> dict:
    """The wall build of a BB scene (or a scene of the theory with its DEM settings)."""
    dem = scene.dem
    layout = dem.wall_layout if dem is not None else "random"
    convention = (dem.psi_convention if dem is not None else None) or "density"
    mu = float(scene.mu) if scene.mu is not None else None
    mu_wall = dem.mu_wall if dem is not None and dem.mu_wall is not None else mu
    return {"wall_layout": layout, "psi": float(scene.psi) if scene.psi is not None else None,
            "psi_convention": convention, "mu_wall": mu_wall, "mu": mu}


def same_build(a: dict, b: dict) -> bool:
    """Whether two wall builds are the same (strings equal, numbers within BUILD_TOLERANCE)."""
    for k in BUILD_KEYS:
        x, y = a.get(k), b.get(k)
        if isinstance(x, (int, float)) and isinstance(y, (int, float)):
            if not math.isclose(float(x), float(y), rel_tol=0.0, abs_tol=BUILD_TOLERANCE):
                return False
        elif x != y:
            return False
    return True


def describe_build(build: dict) -> str:
    """One line naming a build (for messages and reports)."""
    psi = build.get("psi")
    psi_txt = f"psi = {math.degrees(psi):.4g} deg" if isinstance(psi, (int, float)) else "psi = ?"
    return (f"{build.get('wall_layout')} walls, {psi_txt} ({build.get('psi_convention')}), "
            f"mu_wall = {build.get('mu_wall')}, mu = {build.get('mu')}")


@dataclass(frozen=True)
class PowerLawWall:
    """``u_slip = slip_coeff T^slip_exponent``, ``D_wall = dissipation_coeff T^dissipation_exponent``,
    ``Q = s u_slip - D_wall`` (module docstring); ``build`` is the wall build it holds for."""

    slip_coeff: float
    dissipation_coeff: float
    slip_exponent: float = 1.0
    dissipation_exponent: float = 0.5
    build: dict = field(default_factory=dict, compare=False, hash=False)

    params = ("slip_coeff", "dissipation_coeff", "slip_exponent", "dissipation_exponent")
    name = "PowerLawWall"

    def __post_init__(self):
        for k in ("slip_coeff", "dissipation_coeff"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 <= v < math.inf):
                raise ParameterError(k, v, "must be a finite number >= 0")
        for k in ("slip_exponent", "dissipation_exponent"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (-5.0 <= v <= 5.0):
                raise ParameterError(k, v, "must be a number in [-5, 5]")

    def values(self, T, s):
        """(u_slip, D_wall, Q) at temperature T and shear stress s (arrays or floats)."""
        u = self.slip_coeff * T ** self.slip_exponent
        D = self.dissipation_coeff * T ** self.dissipation_exponent
        return u, D, s * u - D

    def flux_and_slip(self, model, nu, s):
        """The flux into the flow and the slip at the wall, each (value, d/dnu, d/ds), at the
        model's state there: T = 1/f1(nu), so dT/dnu = -phi'/(a1 phi^2)."""
        _, _, ph, ph1, _, _ = model._point(nu)
        T = 1.0 / (model.a1 * ph)
        dT = -ph1 / (model.a1 * ph * ph)
        u, D, q = self.values(T, s)
        du = self.slip_exponent * u / T * dT
        dD = self.dissipation_exponent * D / T * dT
        return (q, s * du - dD, u), (u, du, 0.0 * du)

    def to_mapping(self) -> dict:
        return {"form": self.name, **{k: float(getattr(self, k)) for k in self.params}}


WALL_FORMS = {"PowerLawWall": PowerLawWall}
