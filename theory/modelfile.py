"""Model files: the fitted g0, f0 and f2 forms that ``shearband calibrate`` writes and ``--model`` reads.

A model file (``model.toml``) names the material it was calibrated for, the forms with their
parameters, and (informational, for provenance) the fit: which parameters were free, their
standard errors and correlation, chi-square, the runs used with their scene hashes, and the
software versions::

    format = 1

    [material]
    e = 0.7
    epsilon = 0.53

    [g0]
    form = "G0Paper"
    nu_s = 0.5912

    [f0]
    form = "F0Paper"
    coeff = 2.07
    nu_0 = 0.49
    nu_c = 0.64
    exponent = 1.5

    [f2]                 # optional: f2 = r(nu) a2 phi, r of the form (default F2Scale, scale 1: Table I's)
    form = "F2Power"     # F2Scale (scale), F2Power (scale, exponent), F2Cutoff (scale, exponent, cutoff),
                         # F2Kinetic (scale, exponent, kinetic)
    scale = 1.1
    exponent = 0.05

    [walls]              # optional: a wall law (theory.walllaw) for one wall build
    form = "PowerLawWall"
    slip_coeff = 3.1
    ...
    [walls.build]        # the build it holds for; other scenes are solved with Eqs. 11-12
    wall_layout = "random"
    psi = 0.785398
    psi_convention = "density"
    mu_wall = 0.5
    mu = 0.5
    [walls.fit]          # informational: free parameters, standard errors, covariance, runs

    [fit]                # optional from here on
    ...
    [[runs]]
    ...
    [software]
    ...

:func:`load` returns a :class:`ModelSpec`; ``spec.model()`` is the :class:`~theory.model.Model`
the solver accepts (``solve(..., model=spec.model())``), ``spec.g0``, ``spec.f0`` and ``spec.f2``
the forms, ``spec.walls`` the wall law (or None); ``spec.solve_kwargs(scene)`` gives the model and
the wall law, the law only where the scene's wall build is the law's.  An ``[f2]`` table without
``form`` holds only ``scale`` (an F2Scale).  Every form's parameters are range-checked at load,
and across the forms f0 must diverge beyond g0 (``f0.nu_c > g0.nu_s``: f0 is negative past
nu_c).  Anything wrong with the file is a :class:`~theory.kit.errors.ParameterError` naming the file
and the key (one line, exit code 2 on the command line).  :func:`dumps` writes the same layout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from theory.f2forms import F2Cutoff, F2Kinetic, F2Power, F2Scale
from theory.kit.errors import ParameterError
from theory.kit.tomlfile import check_range, dumps, read  # noqa: F401  (dumps writes a model file)
from theory.model import F0Paper, G0Paper, Model
from theory.walllaw import BUILD_KEYS, WALL_FORMS, describe_build, same_build, wall_build

FORMAT = 1
G0_FORMS = {"G0Paper": G0Paper}
F0_FORMS = {"F0Paper": F0Paper}
F2_FORMS = {"F2Scale": F2Scale, "F2Power": F2Power, "F2Cutoff": F2Cutoff, "F2Kinetic": F2Kinetic}
SECTIONS = ("format", "description", "created", "material", "g0", "f0", "f2", "fit", "runs", "software", "walls")


@dataclass(frozen=True)
class ModelSpec:
    """What a model file defines: the material and the g0, f0 and f2 forms."""

    e: float
    epsilon: float
    g0: object
    f0: object
    f2: object = F2Scale()
    path: str = field(default="", compare=False)
    fit: dict = field(default_factory=dict, compare=False)
    runs: list = field(default_factory=list, compare=False)
    walls: object = None
    walls_fit: dict = field(default_factory=dict, compare=False)

    @property
    def nu_s(self) -> float:
        return float(self.g0.nu_s)

    @property
    def f2_scale(self) -> float:
        """The f2 form's scale (for F2Scale the whole ratio to Table I's f2)."""
        return float(self.f2.scale)

    def model(self) -> Model:
        return Model(self.e, self.epsilon, self.nu_s, g0=self.g0, f0=self.f0, f2=self.f2)

    def check_material(self, e: float, epsilon: float, where: str = "") -> None:
        """Refuse a scene of another material than the one this model was calibrated for."""
        for name, mine, theirs in (("e", self.e, e), ("epsilon", self.epsilon, epsilon)):
            if not math.isclose(mine, theirs, rel_tol=1e-9, abs_tol=1e-12):
                raise ParameterError("--model", self.path or None,
                                     f"was calibrated for {name} = {mine:g}, the scene has {name} = {theirs:g}; "
                                     "calibrate runs of this material", where)

    def solve_kwargs(self, scene) -> dict:
        """Keywords of theory.solve/sweep for a scene with this model's forms (material checked)
        and its wall law where the scene's wall build is the law's (:meth:`wall_law_for`)."""
        self.check_material(scene.e, scene.epsilon, where=scene.name or "scene")
        kw = {k: v for k, v in scene.theory_params().items() if k in ("psi", "H")} | {"model": self.model()}
        law = self.wall_law_for(scene)
        if law is not None:
            kw["wall_law"] = law
        return kw

    def wall_law_for(self, scene):
        """The model's wall law if the scene has bumpy walls of the law's build, else None."""
        if self.walls is None or scene.case not in ("BB", "BE"):
            return None
        return self.walls if same_build(self.walls.build, wall_build(scene)) else None

    def walls_note(self, scene) -> str:
        """Which law holds at the scene's bumpy walls, and why (one line for reports)."""
        if scene.case not in ("BB", "BE"):
            return "no bumpy wall"
        if self.walls is None:
            return "Eqs. 11-12 (the model file has no wall law)"
        if self.wall_law_for(scene) is not None:
            return f"the model's wall law {self.walls.name} (fitted for {describe_build(self.walls.build)})"
        return (f"Eqs. 11-12 (the model's wall law holds for {describe_build(self.walls.build)}; "
                f"the scene has {describe_build(wall_build(scene))})")

    @property
    def hash(self) -> str:
        """SHA-256 of what defines the theory (material, forms): names report folders."""
        import hashlib
        import json

        blob = json.dumps({k: v for k, v in self.summary().items() if k != "model_file"}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def summary(self) -> dict:
        """The parameters as a flat dict (for JSON output); ``f2`` only when the form is not an
        F2Scale (whose scale is ``f2_scale``)."""
        out = {"model_file": self.path, "e": self.e, "epsilon": self.epsilon, "f2_scale": self.f2_scale,
               "g0": {"form": type(self.g0).__name__, **_params(self.g0)},
               "f0": {"form": type(self.f0).__name__, **_params(self.f0)}}
        if not isinstance(self.f2, F2Scale):
            out["f2"] = {"form": type(self.f2).__name__, **_params(self.f2)}
        if self.walls is not None:
            out["walls"] = self.walls.to_mapping() | {"build": dict(self.walls.build)}
        return out


def solve_kwargs(spec, scene) -> dict:
    """theory.solve keywords for a scene: its own parameters, or those of a model file (``spec``)."""
    return scene.theory_params() if spec is None else spec.solve_kwargs(scene)


def _params(form) -> dict:
    return {n: float(getattr(form, n)) for n in getattr(form, "params", ())}


def _err(path, key, allowed, value=None):
    return ParameterError(key, value, allowed, where=str(path))


def _form(path, table, forms, name, also=()):
    """The form of a table ``form = ..., parameters``; keys in ``also`` are allowed and ignored."""
    if not isinstance(table, dict):
        raise _err(path, f"[{name}]", "must be a table with form = ... and the form's parameters")
    kind = table.get("form")
    if kind not in forms:
        raise _err(path, f"{name}.form", f"must be one of {', '.join(forms)}", kind)
    cls = forms[kind]
    known = set(cls.params)
    extra = sorted(set(table) - known - {"form"} - set(also))
    if extra:
        raise _err(path, f"{name}.{extra[0]}", f"is not a parameter of {kind} ({', '.join(cls.params)})")
    missing = [k for k in cls.params if k not in table]
    if missing:
        raise _err(path, f"{name}.{missing[0]}", f"must be given ({kind} needs {', '.join(cls.params)})")
    kw = {k: check_range(f"{name}.{k}", table[k], where=str(path)) for k in cls.params}
    try:
        return cls(**kw)
    except ParameterError as exc:
        raise _err(path, f"{name}.{exc.name}", exc.allowed, exc.value) from None


def from_mapping(data: dict, path: str = "") -> ModelSpec:
    """A ModelSpec from the parsed TOML of a model file (validated)."""
    extra = sorted(set(data) - set(SECTIONS))
    if extra:
        raise _err(path, extra[0], f"is not a key of a model file ({', '.join(SECTIONS)})")
    if data.get("format") != FORMAT:
        raise _err(path, "format", f"must be {FORMAT} (a model file written by shearband calibrate)",
                   data.get("format"))
    mat = data.get("material")
    if not isinstance(mat, dict):
        raise _err(path, "[material]", "must be a table with e and epsilon")
    bad = sorted(set(mat) - {"e", "epsilon", "mu"})
    if bad:
        raise _err(path, f"material.{bad[0]}", "is not a material key (e, epsilon, mu)")
    e = check_range("material.e", mat.get("e"), 0.0, 1.0 + 1e-15, where=str(path))
    epsilon = check_range("material.epsilon", mat.get("epsilon"), 0.0, 1.0 + 1e-15, where=str(path))
    g0 = _form(path, data.get("g0"), G0_FORMS, "g0")
    f0 = _form(path, data.get("f0"), F0_FORMS, "f0")
    f2 = _f2_form(path, data.get("f2", {}))
    if not f0.nu_c > g0.nu_s:   # past nu_c f0 is negative: no dissipation length in (nu_c, nu_s)
        raise _err(path, "f0.nu_c", f"must exceed g0.nu_s = {g0.nu_s:g} (f0 diverges at nu_c and is negative "
                   "beyond)", f0.nu_c)
    fit = data.get("fit", {})
    runs = data.get("runs", [])
    if not isinstance(fit, dict) or not isinstance(runs, list):
        raise _err(path, "[fit]/[[runs]]", "must be a table and an array of tables")
    walls, walls_fit = _walls(path, data["walls"]) if "walls" in data else (None, {})
    return ModelSpec(e, epsilon, g0, f0, f2, str(path), fit, runs, walls, walls_fit)


def _walls(path, table):
    """The wall law of a ``[walls]`` table and its fit (validated)."""
    if not isinstance(table, dict):
        raise _err(path, "[walls]", "must be a table with form = ..., the law's parameters and [walls.build]")
    build = table.get("build")
    if not isinstance(build, dict) or sorted(set(build) - set(BUILD_KEYS)) or any(k not in build for k in BUILD_KEYS[:3]):
        raise _err(path, "[walls.build]", f"must be a table of the wall build ({', '.join(BUILD_KEYS)})")
    fit = table.get("fit", {})
    if not isinstance(fit, dict):
        raise _err(path, "[walls.fit]", "must be a table")
    law_table = {k: v for k, v in table.items() if k not in ("build", "fit")}
    law = _form(path, law_table, WALL_FORMS, "walls")
    return dataclasses.replace(law, build=dict(build)), fit


def _f2_form(path, table):
    """The [f2] table: a form with its parameters, or (no form) a plain scale; ``<param>_se``
    keys are informational."""
    if not isinstance(table, dict):
        raise _err(path, "[f2]", "must be a table with form = ... and the form's parameters")
    if "form" not in table:
        table = {"form": "F2Scale", **table}
        if not set(table) <= {"form", "scale", "scale_se"}:
            extra = sorted(set(table) - {"form", "scale", "scale_se"})[0]
            raise _err(path, f"f2.{extra}", "is not a key of an [f2] table without form (scale, scale_se)")
        table.setdefault("scale", 1.0)
    cls = F2_FORMS.get(table["form"])
    also = [f"{k}_se" for k in cls.params] if cls else []
    return _form(path, table, F2_FORMS, "f2", also)


def load(path) -> ModelSpec:
    """Read and validate a model file."""
    return from_mapping(read(path, "--model", folder="give its model.toml"), str(Path(path)))


def mapping(e: float, epsilon: float, g0, f0, f2=1.0, **extra) -> dict:
    """The mapping of a model file for these forms (``f2``: an f2 form or a number, the scale of
    an F2Scale; ``extra``: fit, runs, software, ...)."""
    out = {"format": FORMAT}
    for k in ("description", "created"):
        if k in extra:
            out[k] = extra.pop(k)
    out["material"] = {"e": float(e), "epsilon": float(epsilon)}
    out["g0"] = {"form": type(g0).__name__, **_params(g0)}
    out["f0"] = {"form": type(f0).__name__, **_params(f0)}
    f2 = F2Scale(float(f2)) if isinstance(f2, (int, float)) and not isinstance(f2, bool) else f2
    out["f2"] = {"form": type(f2).__name__, **_params(f2)}
    out.update(extra)
    return out


def spec_of(model: Model, path: str = "") -> ModelSpec:
    """The ModelSpec of a Model (its forms must be ones a model file can name)."""
    for form, forms in ((model.g0_form, G0_FORMS), (model.f0_form, F0_FORMS), (model.f2_form, F2_FORMS)):
        if type(form).__name__ not in forms:
            raise ParameterError("model", repr(form), "a model file holds only "
                                 f"{', '.join({**G0_FORMS, **F0_FORMS, **F2_FORMS})}")
    return ModelSpec(model.e, model.epsilon, dataclasses.replace(model.g0_form), dataclasses.replace(model.f0_form),
                     dataclasses.replace(model.f2_form), path)
