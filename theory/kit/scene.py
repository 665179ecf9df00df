"""A scene: one steady plane-shear case, as a small frozen value.

A scene is loaded from a TOML file in ``inputs/`` (or built from keyword arguments, as the
command line does) and carries only what its case needs: an EE scene has no ``psi`` and no
``H``; a BE scene has ``psi`` but no ``H``.  Unknown or irrelevant keys are errors.

All quantities are dimensionless in units of the sphere diameter ``d``, the particle density
``rho`` and the pressure ``p``: velocities in ``(p/rho)^(1/2)``, times in ``d (rho/p)^(1/2)``.

An SS scene (homogeneous simple shear, DEM only) has the inertial number ``I`` in place of
``U``, ``H`` and ``psi``, and its own ``[dem]`` table (:class:`SSDemSettings`).

Example (``inputs/bb-h10-u1.toml``)::

    case = "BB"
    U = 1.0
    H = 10.0
    psi = "pi/4"
    e = 0.7
    mu = 0.5          # epsilon = 0.53, nu_s = 0.587 from the literature table below

    [dem]
    wall_area = 100.0

The identity of a scene is the SHA-256 of its key-sorted JSON (the habit of signac's
``calc_id``); its first 12 hex digits name run folders and, when no seed is given, derive the
DEM random seed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from theory.kit.errors import ParameterError
from theory.kit.tomlfile import check_range, dumps, read

#: The cases of the theory's plane-shear solver.
CASES = ("EE", "BE", "BB")
#: Every case a scene may hold: the solver's, and "SS", homogeneous simple shear (DEM only: a
#: fully periodic box under Lees-Edwards boundaries at fixed pressure and inertial number I).
SCENE_CASES = CASES + ("SS",)

#: Paper defaults (Berzi & Jenkins 2015, Sec. III).
PAPER_DOI = "10.1063/1.4914920"
DEFAULTS = {"e": 0.7, "mu": 0.5, "psi": math.pi / 4, "H": 10.0}

#: Contact friction -> (effective restitution epsilon, jamming fraction nu_s), as used by
#: Berzi & Jenkins 2015 (doi:10.1063/1.4914920, Sec. III) after Larcher & Jenkins 2013
#: (Phys. Fluids 25, 113301) for epsilon and Chialvo, Sun & Sundaresan 2012
#: (doi:10.1103/PhysRevE.85.021305) for nu_s.  Both entries are for e = 0.7.
FRICTION_TABLE = {0.5: (0.53, 0.587), 0.1: (0.59, 0.613)}

WALL_LAYOUTS = ("random", "regular", "square")
#: How a plane array realises psi (``sin psi = (d + l)/(2 d)`` is a construction of disks in a
#: row): "density", the areal density n = 1/(d + l)^2 (the default); "spacing", the
#: nearest-neighbour distance d + l; "resting", the angle from the wall normal at which a sphere
#: resting in a hole touches the wall spheres.
PSI_CONVENTIONS = ("density", "spacing", "resting")
#: [dem] keys added after the first scenes were hashed: left out of the hash when not given,
#: so older scenes keep their identity and their run folders.
OPTIONAL_DEM_KEYS = ("mu_wall", "psi_convention", "wall_length")


#: A scene's name names its run and report folders (``<name>-<short hash>``): one plain file-name
#: component of these characters, not "." or "..", at most MAX_NAME_LENGTH of them (a folder
#: name stays far below the file systems' 255 bytes with the hash and the prefixes of a job).
NAME_CHARACTERS = re.compile(r"[A-Za-z0-9._-]+")
MAX_NAME_LENGTH = 100


def check_name(name, where: str = "", origin: str = "") -> str:
    """``name`` if it may name a folder (NAME_CHARACTERS, at most MAX_NAME_LENGTH), else a
    ParameterError; "" (no name) is allowed.  ``origin`` says where a name not given came from."""
    if not isinstance(name, str):
        raise ParameterError("name", name, "must be a string", where)
    if name and (len(name) > MAX_NAME_LENGTH or not NAME_CHARACTERS.fullmatch(name) or name in (".", "..")):
        raise ParameterError("name", name if len(name) <= 2 * MAX_NAME_LENGTH else name[:MAX_NAME_LENGTH] + "...",
                             f"must be one plain file-name component: letters, digits, '-', '_' and '.', not '.' "
                             f"or '..', at most {MAX_NAME_LENGTH} characters (it names the run folder){origin}", where)
    return name


_PI_EXPR = re.compile(r"^\s*(?:(\d+(?:\.\d*)?)\s*\*?\s*)?pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$")


def parse_angle(value, name="psi", where=""):
    """An angle in radians, given as a number or as a string like ``"pi/4"`` or ``"3*pi/8"``."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
        m = _PI_EXPR.match(value)
        if not m:
            raise ParameterError(name, value, "must be a number in radians or a string like 'pi/4'", where)
        num = float(m.group(1)) if m.group(1) else 1.0
        den = float(m.group(2)) if m.group(2) else 1.0
        if den == 0:
            raise ParameterError(name, value, "division by zero", where)
        return num * math.pi / den
    return value


#: Bounds of the DEM settings that keep a run within one machine (24 GiB, 2 cores) and within
#: what LAMMPS accepts; each refusal names its reason (SIZE_LIMIT names the machine).
SIZE_LIMIT = "to fit a machine of 24 GiB and 2 cores"
#: Largest wall area, d^2: the two wall arrays of 1e5 d^2 take 0.5 GB and 90 s to build.
MAX_WALL_AREA = 1.0e5
#: Most flowing spheres of a DEM run (H wall_area for BB, n_spheres for SS): LAMMPS holds about
#: 0.5 KB per sphere (0.48 GB measured for a million granular spheres in contact), each dump
#: frame 0.2 KB per sphere of text, and a million spheres take days of production on 2 cores.
MAX_DEM_SPHERES = 1_000_000
#: Largest seed: LAMMPS reads a seed as a 32-bit signed integer.
MAX_SEED = 2**31 - 1
#: Fewest time steps per binary collision time: below pi/2 the velocity-Verlet integration of
#: a contact is unstable (LAMMPS fails at 1.5); 8 is the coarsest step the stability matrix ran
#: within the theory's regime (python benchmarks/stability_matrix.py, docs/results/stability-matrix.md).
MIN_TIMESTEP = 8.0


@dataclass(frozen=True)
class DemSettings:
    """What only the DEM view of a scene needs (the ``[dem]`` table of a scene file).

    wall_area:   area of each wall in d^2 (square, periodic in x and z).
    stiffness:   normal contact stiffness k/(p d); large values approach the rigid limit.
    timestep:    time step as a fraction of the binary collision time t_c (dt = t_c/timestep).
    seed:        random seed; derived from the scene hash when not given.
    target_se:   relative standard error of s/p at which production stops.
    max_time:    limit on simulated production time, in d (rho/p)^(1/2).
    wall_layout: "random" (glued spheres at random, mean spacing from psi), "regular"
                 (hexagonal) or "square".
    stresses:    whether the dumps carry what stress profiles need.
    mu_wall:     friction of the contacts between flowing and wall spheres (default: mu, as
                 every contact); Eq. 11 treats wall collisions as smooth.
    psi_convention: how the array realises psi (PSI_CONVENTIONS; default "density"; the
                 random layout has only "density").
    wall_length: least length of the walls in the flow direction x, d (default: the nearly
                 square cell of the wall area); the cell is then about wall_area / wall_length
                 wide in z (whole even rows with the density within 5 %: Lx can exceed it by
                 up to two lattice steps).
    """

    wall_area: float = 100.0
    stiffness: float = 1.0e4
    timestep: float = 50.0
    seed: int | None = None
    target_se: float = 0.01
    max_time: float = 2000.0
    wall_layout: str = "random"
    stresses: bool = True
    mu_wall: float | None = None
    psi_convention: str | None = None
    wall_length: float | None = None

    def validate(self, where: str = "") -> "DemSettings":
        w = f"{where}[dem]" if where else "[dem]"
        check_range("wall_area", self.wall_area, 0, MAX_WALL_AREA, hi_open=False, where=w,
                    why=f"d^2, {SIZE_LIMIT}: the wall arrays of {MAX_WALL_AREA:g} d^2 take 0.5 GB to build")
        _check_contacts(self, w)
        check_range("max_time", self.max_time, 0, None, where=w)
        _check_seed(self.seed, w)
        if self.wall_layout not in WALL_LAYOUTS:
            raise ParameterError("wall_layout", self.wall_layout, f"must be one of {', '.join(WALL_LAYOUTS)}", w)
        if not isinstance(self.stresses, bool):
            raise ParameterError("stresses", self.stresses, "must be true or false", w)
        if self.mu_wall is not None:
            check_range("mu_wall", self.mu_wall, 0, None, lo_open=False, where=w)
        if self.psi_convention is not None:
            if self.psi_convention not in PSI_CONVENTIONS:
                raise ParameterError("psi_convention", self.psi_convention,
                                     f"must be one of {', '.join(PSI_CONVENTIONS)}", w)
            if self.wall_layout == "random" and self.psi_convention != "density":
                raise ParameterError("psi_convention", self.psi_convention, "a random wall array realises psi "
                                     "by its density only (use wall_layout = 'regular' or 'square')", w)
        if self.wall_length is not None:
            check_range("wall_length", self.wall_length, 0, None, where=w)
            if self.wall_length * self.wall_length > 25 * self.wall_area:
                raise ParameterError("wall_length", self.wall_length, "must be at most 5 (wall_area)^(1/2) "
                                     "(the wall would be narrower than a fifth of its length)", w)
        return self


#: Fewest spheres an SS box may hold: its side, at the densest packing of equal spheres
#: (nu = 0.64), must be at least MIN_SS_SIDE diameters, so that a sphere does not meet its own
#: periodic image within the contact cutoff and the velocity profile spans several layers.
MIN_SS_SIDE = 5.0
MIN_SS_SPHERES = math.ceil(0.64 * MIN_SS_SIDE**3 / (math.pi / 6.0))
#: Largest inertial number of an SS scene (beyond it the flow is a dilute gas, not dense flow).
MAX_SS_I = 1.0


@dataclass(frozen=True)
class SSDemSettings:
    """The ``[dem]`` table of an SS scene (homogeneous simple shear in a periodic box).

    n_spheres:  spheres in the box (at least MIN_SS_SPHERES).
    stiffness:  normal contact stiffness k/(p d), as in BB (and BB's default).
    timestep:   dt = t_c/timestep, as in BB (and BB's default).
    seed:       random seed; derived from the scene hash when not given.
    target_se:  relative standard error of s/p at which production stops (BB's default).
    max_strain: limit on the shear strain of production.
    max_time:   limit on production time, d (rho/p)^(1/2) (none by default).
    """

    n_spheres: int = 1000
    stiffness: float = DemSettings.stiffness
    timestep: float = DemSettings.timestep
    seed: int | None = None
    target_se: float = DemSettings.target_se
    max_strain: float = 20.0
    max_time: float | None = None

    def validate(self, where: str = "") -> "SSDemSettings":
        w = f"{where}[dem]" if where else "[dem]"
        n = self.n_spheres
        if isinstance(n, bool) or not isinstance(n, int) or n < MIN_SS_SPHERES:
            raise ParameterError("n_spheres", n, f"must be an integer >= {MIN_SS_SPHERES} (a periodic box of side "
                                 f">= {MIN_SS_SIDE:g} d at nu = 0.64)", w)
        check_spheres("n_spheres", n, w)
        _check_contacts(self, w)
        check_range("max_strain", self.max_strain, 0, None, where=w)
        if self.max_time is not None:
            check_range("max_time", self.max_time, 0, None, where=w)
        _check_seed(self.seed, w)
        return self


def check_spheres(name: str, n, where: str = "") -> None:
    """Refuse a DEM run of more than MAX_DEM_SPHERES flowing spheres (``n``, named ``name``)."""
    if n > MAX_DEM_SPHERES:
        raise ParameterError(name, n, f"must be at most {MAX_DEM_SPHERES} flowing spheres, {SIZE_LIMIT} (LAMMPS "
                             "holds 0.5 KB per sphere, a dump frame 0.2 KB per sphere; a million take days on "
                             "2 cores)", where)


def _check_contacts(dem, where: str) -> None:
    """The settings of the contacts and of the stopping rule that every [dem] table has."""
    check_range("stiffness", dem.stiffness, 0, None, where=where)
    check_range("timestep", dem.timestep, MIN_TIMESTEP, None, lo_open=False, where=where,
                why="time steps per collision time: coarser steps make the contacts unstable")
    check_range("target_se", dem.target_se, 0, 1, where=where)


def _check_seed(seed, where: str) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 1 <= seed <= MAX_SEED):
        raise ParameterError("seed", seed, f"must be an integer in [1, {MAX_SEED}] (LAMMPS reads a seed as a "
                             "32-bit integer)", where)


def _material(params: dict, where: str) -> tuple:
    """(e, mu, epsilon, nu_s) of a scene: given values, else the literature table."""
    e = check_range("e", params.get("e", DEFAULTS["e"]), 0, 1, hi_open=False, where=where)
    mu = params.get("mu")
    if mu is not None:
        mu = check_range("mu", mu, 0, None, lo_open=False, where=where)
    eps, nu_s = params.get("epsilon"), params.get("nu_s")
    if mu is None:
        # paper defaults: mu = 0.5 with epsilon = 0.53 and nu_s = 0.587
        mu = DEFAULTS["mu"]
        eps = FRICTION_TABLE[mu][0] if eps is None else eps
        nu_s = FRICTION_TABLE[mu][1] if nu_s is None else nu_s
    elif eps is None or nu_s is None:
        if mu == 0.0 and eps is None:
            eps = e  # frictionless spheres: no rotational dissipation, epsilon = e
        if (eps is None or nu_s is None) and mu in FRICTION_TABLE and e == DEFAULTS["e"]:
            t_eps, t_nus = FRICTION_TABLE[mu]
            eps = t_eps if eps is None else eps
            nu_s = t_nus if nu_s is None else nu_s
        if eps is None or nu_s is None:
            missing = "epsilon" if eps is None else "nu_s"
            raise ParameterError(missing, None, f"must be given with mu = {mu:g}: the literature table has "
                                 f"entries only for e = 0.7 and mu in {sorted(FRICTION_TABLE)}", where)
    eps = check_range("epsilon", eps, 0, 1, hi_open=False, where=where)
    nu_s = check_range("nu_s", nu_s, 0.4, 0.64, where=where)
    return e, mu, eps, nu_s


@dataclass(frozen=True)
class Scene:
    """One steady plane-shear case (dimensionless in d, rho, p).

    case:    "EE" (two erodible boundaries), "BE" (erodible bottom at y = 0, bumpy top wall at
             y = delta, as in Fig. 1 of the paper), "BB" (two bumpy walls) or "SS"
             (homogeneous simple shear in a periodic box, DEM only).
    U:       velocity of the upper boundary relative to the lower one, in (p/rho)^(1/2)
             (None for SS).
    e:       normal coefficient of restitution.
    epsilon: effective coefficient of restitution (includes the effect of friction).
    nu_s:    volume fraction at which g0 diverges; the erodible bed sits at 0.99 nu_s.
    mu:      contact friction (the DEM needs it; the theory uses epsilon and nu_s).
    psi:     bumpiness of the rigid wall(s), radians (BE and BB only).
    H:       hold-up, flowing spheres per unit wall area d^2 (BB only).
    I:       inertial number gamma_dot d (rho/p)^(1/2) of the shear (SS only).
    dem:     DEM settings (SSDemSettings for SS), or None for a theory-only scene.
    """

    case: str
    U: float | None = None
    e: float = DEFAULTS["e"]
    epsilon: float = 0.53
    nu_s: float = 0.587
    mu: float | None = DEFAULTS["mu"]
    psi: float | None = None
    H: float | None = None
    name: str = ""
    description: str = ""
    dem: DemSettings | SSDemSettings | None = None
    I: float | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_params(cls, case: str, U: float, *, where: str = "", dem: Mapping | DemSettings | None = None,
                    name: str = "", description: str = "", **params: Any) -> "Scene":
        """Build and validate a scene; paper defaults apply to what is not given.

        ``params`` may hold ``e``, ``mu``, ``epsilon``, ``nu_s``, ``psi`` and ``H``; a value of
        None means "not given".  Keys that the case does not use are errors.
        """
        if not isinstance(case, str) or case.upper() not in SCENE_CASES:
            raise ParameterError("case", case, f"must be one of {', '.join(SCENE_CASES)}", where)
        case = case.upper()
        params = {k: v for k, v in params.items() if v is not None}
        allowed = {"e", "mu", "epsilon", "nu_s", "psi", "H"}
        if case == "SS":
            return cls._simple_shear(U, params, where, dem, name, description)
        unknown = sorted(set(params) - allowed)
        if unknown:
            raise ParameterError(unknown[0], params[unknown[0]], f"unknown parameter; allowed: {', '.join(sorted(allowed))}", where)
        if case == "EE":
            for key in ("psi", "H"):
                if key in params:
                    raise ParameterError(key, params[key], "not used by case EE (two erodible boundaries)", where)
        if case == "BE" and "H" in params:
            raise ParameterError("H", params["H"], "not used by case BE (the erodible bed sets the gap)", where)

        U = check_range("U", U, 0, None, lo_open=False, where=where)
        e, mu, eps, nu_s = _material(params, where)
        psi = H = None
        if case in ("BE", "BB"):
            psi = parse_angle(params.get("psi", DEFAULTS["psi"]), where=where)
            psi = check_range("psi", psi, 0, math.pi / 2, hi_open=False, where=where)
        if case == "BB":
            H = check_range("H", params.get("H", DEFAULTS["H"]), 0, None, where=where)
        if isinstance(dem, Mapping):
            dem = _dem_from_mapping(dem, where)
        elif dem is not None:
            dem = dem.validate(where)
        if case == "BB" and dem is not None:
            check_spheres("H * wall_area", round(H * dem.wall_area), where)
        return cls(case=case, U=U, e=e, epsilon=eps, nu_s=nu_s, mu=mu, psi=psi, H=H,
                   name=check_name(name, where), description=str(description), dem=dem)

    @classmethod
    def _simple_shear(cls, U, params: dict, where: str, dem, name: str, description: str) -> "Scene":
        """An SS scene: I, the material, and an SSDemSettings table (always present: SS is DEM only)."""
        if U is not None:
            raise ParameterError("U", U, "not used by case SS (the inertial number I sets the shear rate)", where)
        for key in ("psi", "H", "nu"):
            if key in params:
                why = ("fixed volume fraction is not offered: SS runs at fixed pressure, give I" if key == "nu"
                       else "not used by case SS (a periodic box: no walls, no hold-up)")
                raise ParameterError(key, params[key], why, where)
        allowed = {"I", "e", "mu", "epsilon", "nu_s"}
        unknown = sorted(set(params) - allowed)
        if unknown:
            raise ParameterError(unknown[0], params[unknown[0]], f"unknown parameter for case SS; allowed: "
                                 f"{', '.join(sorted(allowed))}", where)
        if "I" not in params:
            raise ParameterError("I", None, "must be given for case SS (inertial number gamma_dot d (rho/p)^(1/2), "
                                 f"in (0, {MAX_SS_I:g}])", where)
        I = check_range("I", params["I"], 0, MAX_SS_I, hi_open=False, where=where)
        e, mu, eps, nu_s = _material(params, where)
        if isinstance(dem, SSDemSettings):
            dem = dem.validate(where)
        else:
            dem = _ss_dem_from_mapping(dem or {}, where)
        return cls(case="SS", U=None, e=e, epsilon=eps, nu_s=nu_s, mu=mu, I=I,
                   name=check_name(name, where), description=str(description), dem=dem)

    @classmethod
    def from_mapping(cls, data: Mapping, where: str = "") -> "Scene":
        data = dict(data)
        if "case" not in data:
            raise ParameterError("case", None, f"must be given (one of {', '.join(SCENE_CASES)})", where)
        is_ss = isinstance(data["case"], str) and data["case"].upper() == "SS"
        if "U" not in data and not is_ss:
            raise ParameterError("U", None, "must be given (top-wall velocity in (p/rho)^(1/2), >= 0)", where)
        case, U = data.pop("case"), data.pop("U", None)
        dem = data.pop("dem", None)
        if dem is not None and not isinstance(dem, Mapping):
            raise ParameterError("dem", dem, "must be a table", where)
        name = data.pop("name", "")
        description = data.pop("description", "")
        data.pop("reference", None)  # free text, e.g. a DOI; not part of the physics
        return cls.from_params(case, U, where=where, dem=dem, name=name, description=description, **data)

    @classmethod
    def load(cls, path: str | Path) -> "Scene":
        path = Path(path)
        scene = cls.from_mapping(read(path, "scene", folder="give a scene TOML file"), where=path.name)
        if not scene.name:
            name = check_name(path.stem, path.name, "; the scene gives no name, so its file's name is used: "
                              "give name = \"...\" in the file")
            scene = dataclasses.replace(scene, name=name)
        return scene

    # ------------------------------------------------------------------ identity
    def physics(self) -> dict:
        """The values that define the physics (what the hash covers), without None entries."""
        d = {"case": self.case, "U": self.U, "e": self.e, "epsilon": self.epsilon, "nu_s": self.nu_s,
             "mu": self.mu, "psi": self.psi, "H": self.H, "I": self.I}
        if self.dem is not None:
            d["dem"] = {k: v for k, v in dataclasses.asdict(self.dem).items()
                        if not (k in OPTIONAL_DEM_KEYS and v is None)}
        return {k: v for k, v in d.items() if v is not None}

    def to_dict(self) -> dict:
        d = self.physics()
        if self.name:
            d["name"] = self.name
        if self.description:
            d["description"] = self.description
        return d

    @property
    def hash(self) -> str:
        """SHA-256 of the key-sorted JSON of the physics, as 64 hex digits."""
        blob = json.dumps(self.physics(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()

    @property
    def short_hash(self) -> str:
        return self.hash[:12]

    @property
    def seed(self) -> int:
        """The DEM seed: the one given, else derived from the hash (1 .. 2^31 - 1)."""
        if self.dem is not None and self.dem.seed is not None:
            return self.dem.seed
        return int(self.hash[:8], 16) % (2**31 - 2) + 1

    def theory_params(self) -> dict:
        """Keywords for :func:`theory.solve` (what the theory of this case uses)."""
        d = {"e": self.e, "epsilon": self.epsilon, "nu_s": self.nu_s}
        if self.psi is not None:
            d["psi"] = self.psi
        if self.H is not None:
            d["H"] = self.H
        return d

    def to_toml(self) -> str:
        """The scene as TOML text that :meth:`load` reads back to an equal scene."""
        d = self.to_dict()
        if self.dem is not None:
            d["dem"] = {k: v for k, v in dataclasses.asdict(self.dem).items() if v is not None}
        return dumps(d)


def _dem_from_mapping(data: Mapping, where: str, cls=DemSettings, what: str = "DEM setting"):
    """A validated ``[dem]`` table of class ``cls`` (DemSettings, or SSDemSettings for SS)."""
    names = {f.name for f in dataclasses.fields(cls)}
    w = f"{where}[dem]" if where else "[dem]"
    for key in data:
        if key not in names:
            raise ParameterError(key, data[key], f"unknown {what}; allowed: {', '.join(sorted(names))}", w)
    values = dict(data)
    floats = {f.name for f in dataclasses.fields(cls) if "float" in str(f.type)}
    for key in floats:
        if key in values and isinstance(values[key], int) and not isinstance(values[key], bool):
            values[key] = float(values[key])
    return cls(**values).validate(where)


def _ss_dem_from_mapping(data: Mapping, where: str) -> SSDemSettings:
    return _dem_from_mapping(data, where, SSDemSettings, "DEM setting of case SS")
