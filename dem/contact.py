"""Contact model numbers: stiffness, damping from e, binary collision time and time step.

Linear spring-dashpot (LAMMPS ``pair_style granular``, normal model ``hooke`` with
``damping coeff_restitution``).  LAMMPS sets the normal damping from e and the effective
mass of the pair,

    eta_n = sqrt(4 m_eff k_n / (1 + (pi / ln e)^2)),

which makes the restitution coefficient of an isolated binary collision exactly e for any
m_eff (the force is allowed to turn slightly attractive at the end of the contact; no
``limit_damping``).  Against a frozen wall sphere LAMMPS takes m_eff = m, against the rigid top
wall m_eff = m M/(m + M) with M the wall's mass, so e is exact there too.

Units: d = rho = p = 1, so the sphere mass is pi/6 and k is given as k/(p d).
"""

from __future__ import annotations

import math

SPHERE_MASS = math.pi / 6.0
#: Tangential stiffness over normal stiffness (Silbert et al. 2001, Phys. Rev. E 64, 051302).
KT_OVER_KN = 2.0 / 7.0
#: Tangential damping as a multiple of the normal damping (none: Silbert et al. 2001).
X_GAMMA_T = 0.0


def damping_ratio(e: float) -> float:
    """zeta = eta_n / (2 sqrt(m_eff k)) for restitution e (0 for e = 1)."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    return -le / math.sqrt(le * le + math.pi**2)


def collision_time(stiffness: float, e: float, m_eff: float = SPHERE_MASS / 2) -> float:
    """Duration of a binary collision of the linear spring-dashpot: pi / omega_damped."""
    omega0 = math.sqrt(stiffness / m_eff)
    return math.pi / (omega0 * math.sqrt(1.0 - damping_ratio(e) ** 2))


def restitution_from_history(v_in: float, v_out: float) -> float:
    """Measured restitution: minus the ratio of the normal relative velocities out and in."""
    return -v_out / v_in
