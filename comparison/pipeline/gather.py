"""Gather validate report folders (or bare DEM run folders) into one table and one figure.

:func:`gather` reads each folder's numbers (a validate folder's ``comparison.json``, or the
comparison of a bare run folder made anew), measures the band thickness of each run with a
central bed (:func:`band_thickness`, the plug of :mod:`comparison.bb.bands`), solves the theory's
curves for each distinct material, bumpiness and hold-up (the BB curve and, for BB, the BE curve
at U/2 that each band of a bed-split flow sees) and writes ``sweep.md``, ``sweep.json`` and
``sweep.png`` (:mod:`comparison.pipeline.report_sweep`).
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np

from comparison.bb.bands import band_widths
from comparison.bb.compare import compare_run
from comparison.pipeline.report_sweep import markdown, plot
from comparison.pipeline.ss_sweep import gather_ss, is_ss_folder
from comparison.pipeline.validate import summary_row
from dem import RunFolder
from theory.curves import against_u, u_grid
from theory.kit.errors import ParameterError
from theory.kit.files import atomic_write, make_folder
from theory.kit.numfmt import to_json
from theory.kit.scene import Scene

#: Points of each theory curve in the figure.
CURVE_POINTS = 30


def band_thickness(y, u_over_U, delta) -> dict:
    """Bed and band thickness from a velocity profile across the gap (theory frame, 0..delta).

    ``y`` bin centres, ``u_over_U`` the DEM's u/U there.  The bed is the plug of
    :func:`comparison.bb.bands.band_widths` (the unsheared region between the two bands of the rate
    definition); returns ``bed`` (its width, 0 without one), ``band`` (``(delta - bed)/2``) and
    ``has_bed``.
    """
    u = np.asarray(u_over_U, dtype=float)
    w = band_widths(y, u, np.zeros_like(u), delta, nu_bed=0.5)
    bed = w["plug"]["width"] if w["plug"] is not None else 0.0
    return {"bed": bed, "band": (w["delta"] - bed) / 2, "has_bed": w["plug"] is not None}


def _row_of(folder: Path) -> dict:
    """One sweep row from a validate report folder, or from a bare DEM run folder."""


    if (folder / "comparison.json").is_file() and (folder / "scene.toml").is_file():
        scene = Scene.load(folder / "scene.toml")
        comp = json.loads((folder / "comparison.json").read_text())
        rf = RunFolder(folder / "run")
        summary = rf.summary if rf.complete else {}
        row = summary_row(scene, comp, summary, folder)
        fp = comp.get("figure_profiles") or {}
    elif (folder / "summary.json").is_file():
        rf = RunFolder.open(folder)
        c = compare_run(rf)
        comp = json.loads(to_json(c.to_dict()))
        row = summary_row(rf.scene, comp, rf.summary, folder)
        fp = {k: np.asarray(v).tolist() for k, v in c.profiles.items()}
    else:
        raise ParameterError("RUN_DIR", str(folder), "is neither a validate report folder (comparison.json, "
                             "scene.toml) nor a DEM run folder (summary.json)")
    row["band"] = None
    if fp.get("y") and row.get("dem_thickness"):
        y = np.array([np.nan if v is None else v for v in fp["y"]], dtype=float)
        u = np.array([np.nan if v is None else v for v in fp["u_over_U"]], dtype=float)
        with contextlib.suppress(ParameterError):   # band None where band_widths refuses the profile
            row["band"] = band_thickness(y, u, row["dem_thickness"])
    return row


def _group_key(row) -> tuple:
    return (row["case"], row.get("H"), row.get("psi"), row.get("scene_material"))


def gather(dirs, out, *, allow_missing: bool = False) -> dict:
    """Rows of every folder, a Markdown table, sweep.json and the figure sweep.png in ``out``."""

    dirs = [Path(d) for d in dirs]
    if not dirs:
        raise ParameterError("RUN_DIR", None, "give at least one folder")

    if all(is_ss_folder(d) for d in dirs):
        return gather_ss(dirs, out, allow_missing=allow_missing)
    rows, missing = [], []
    for d in dirs:
        try:
            row = _row_of(d)
        except Exception as exc:  # noqa: BLE001
            if not allow_missing:
                raise
            missing.append({"folder": str(d), "error": str(exc).splitlines()[0]})
            continue
        scene = Scene.load(d / "scene.toml")
        row["scene_material"] = (scene.e, scene.epsilon, scene.nu_s)
        rows.append(row)
    out = Path(out)
    make_folder(out)
    rows.sort(key=lambda r: (str(_group_key(r)), r["U"]))
    curves = theory_curves(rows)
    md = markdown(rows, curves, missing)
    atomic_write(out / "sweep.md", md)
    atomic_write(out / "sweep.json", to_json({"rows": rows, "missing": missing,
                                              "theory": {k: v for k, v in curves.items()}}) + "\n")
    files = [str(out / "sweep.md"), str(out / "sweep.json")]
    if rows:
        plot(rows, curves, out / "sweep.png")
        files.append(str(out / "sweep.png"))
    return {"rows": rows, "missing": missing, "markdown": md, "files": files}


def theory_curves(rows) -> dict:
    """For each group of rows: the BB theory curve over their U range, and the BE curve at U/2
    (what each band of a bed-split BB flow sees), as lists; keyed by a label."""

    groups = {}
    for r in rows:
        groups.setdefault(_group_key(r), []).append(r)
    out = {}
    for key, rs in groups.items():
        case, H, psi, mat = key
        e, eps, nus = mat
        Us = [r["U"] for r in rs]
        grid = u_grid(Us, n=CURVE_POINTS, floor=(0.01, 0.05))
        params = {"e": e, "epsilon": eps, "nu_s": nus}
        if psi is not None:
            params["psi"] = psi
        label = f"{case} H={H:g}" if H is not None else case
        curve = against_u(case, grid, **params, **({"H": H} if H is not None else {}))
        if case == "BB":
            be = against_u("BE", grid / 2, **params)
            curve["be_U"] = [2 * u for u in be["U"]]
            curve["be_band"] = be["thickness"]
            k = len(be["U"])
            if k >= 2:
                curve["be_slope_at_U"] = {f"{be['U'][i]:.4g}": (be["thickness"][i + 1] - be["thickness"][i])
                                          / (be["U"][i + 1] - be["U"][i]) for i in range(0, k - 1, max(1, k // 5))}
        out[label] = curve
    return out
