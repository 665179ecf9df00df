"""Test-only generator of homogeneous-shear (SS) run folders made from the theory with known forms.

Each folder holds a ``scene.toml`` and a ``summary.json`` laid out as dem writes SS runs
(``case``, ``scene``, ``scene_hash``, ``stress_ratio``, ``volume_fraction``, ``inertial_number``,
``temperature``, ``pressure_measured``, ``shear_rate``, each ``{mean, se}``, and ``regime``).  The means are the
homogeneous theory at each I with the given g0/f0 forms (and f2 form or scale), plus Gaussian noise of
the stated standard errors; the errors written are those standard errors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: Standard errors of the synthetic runs: nu absolute; the others relative.
SE = {"volume_fraction": 5e-4, "stress_ratio": 0.01, "temperature": 0.02, "pressure_measured": 0.005}


def make_runs(root, I_values, *, g0, f0, e=0.7, epsilon=0.53, mu=0.5, f2_scale=1.0, f2=None, seed=0, se=None,
              noise=True, prefix="ss") -> list:
    from theory.model import Model
    from theory.kit.scene import Scene
    from theory.simple_shear import at_inertial

    se = {**SE, **(se or {})}
    m = Model(e, epsilon, g0.nu_s, g0=g0, f0=f0, f2_scale=f2_scale, f2=f2)
    st = at_inertial(I_values, m)
    rng = np.random.default_rng(seed)
    root = Path(root)
    out = []
    for k, I in enumerate(st["I"]):
        truth = {"volume_fraction": st["nu"][k], "stress_ratio": st["stress_ratio"][k],
                 "temperature": st["temperature"][k], "pressure_measured": 1.0}
        err = {"volume_fraction": se["volume_fraction"]}
        err.update({q: se[q] * truth[q] for q in ("stress_ratio", "temperature", "pressure_measured")})
        mean = {q: truth[q] + (err[q] * rng.standard_normal() if noise else 0.0) for q in truth}
        scene = Scene.from_mapping({"case": "SS", "I": float(I), "e": e, "epsilon": epsilon,
                                    "nu_s": 0.587 if mu == 0.5 else g0.nu_s, "mu": mu, "name": f"{prefix}-{k}"})
        summary = {"complete": True, "case": "SS", "scene": scene.to_dict(), "scene_hash": scene.hash,
                   "inertial_number": {"mean": float(I), "se": 0.0},
                   "shear_rate": {"mean": float(I), "se": 0.0},
                   **{q: {"mean": float(mean[q]), "se": float(err[q])} for q in mean},
                   "regime": {"in_theory_regime": True, "banded": False},
                   "versions": {"shearband": "synthetic", "lammps": "none (synthetic)"}}
        folder = root / f"{prefix}-{k:02d}-I{I:.4g}"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "scene.toml").write_text(scene.to_toml())
        (folder / "summary.json").write_text(json.dumps(summary, indent=1))
        out.append(folder)
    return out
