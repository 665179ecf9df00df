"""Extended kinetic theory of steady, dense, collisional plane shear (Berzi & Jenkins 2015).

Public API::

    from theory import solve, sweep, Scene
    sol = solve("BB", 1.0, H=10)          # paper defaults for e, epsilon, nu_s, psi
    sol.stress_ratio, sol.thickness, sol.nu, sol.u, sol.T, sol.Q

Everything is dimensionless in units of the sphere diameter d, the particle density rho and
the pressure p.
"""

from theory.kit.errors import ParameterError, ShearbandError, SolverError
from theory.kit.scene import Scene

__all__ = ["solve", "sweep", "solve_scene", "Scene", "Solution", "Model",
           "ShearbandError", "ParameterError", "SolverError"]

__version__ = "0.1.0"


def __getattr__(name):  # lazy: importing theory.kit.scene must not pull in the solver
    if name in ("solve", "sweep", "solve_scene", "Solution"):
        from theory import solver
        return getattr(solver, name)
    if name == "Model":
        from theory.model import Model
        return Model
    raise AttributeError(f"module 'theory' has no attribute {name!r}")
