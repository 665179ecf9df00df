"""Sweeps: validate a set of scenes, several at a time within the cores, and gather them.

:func:`run_sweep` runs :func:`comparison.validate.validate` for each scene in a pool of
``jobs`` worker processes (each DEM run takes ``np`` MPI ranks; ``jobs * np`` may not exceed the
cores), then :func:`gather` reads the report folders back into one table (``sweep.md``,
``sweep.json``) and one figure (``sweep.png``): s/p and the thickness against U, DEM beside the
theory's curves (:func:`theory.sweep`) for each distinct material, bumpiness and hold-up.

Band thickness of a BB run with a central erodible bed (the transition of Fig. 6).  Where the
DEM velocity profile has a central region that is not sheared, the flow is two BE bands on a
bed: :func:`band_thickness` measures it as the region where the local shear rate is below
``BED_RATE_FRACTION`` of the mean rate ``U / delta``, after a running mean over
``BED_SMOOTH`` d, and returns each band's thickness ``(delta - bed)/2``.  By symmetry each
band is sheared at U/2, so the figure sets it beside the theory's BE thickness at U/2 and the
paper's stated BE slopes (30 to 45 diameters per unit of U, Sec. III).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import sys
import time
from pathlib import Path

import numpy as np

from theory.errors import ParameterError
from theory.scene import Scene

#: A bin belongs to the bed where its shear rate is below this fraction of U/delta.
BED_RATE_FRACTION = 0.1
#: Running mean of u/U over this width, in d, before differentiating.
BED_SMOOTH = 1.0
#: The paper's BE thickness slopes d(delta/d)/d(U/(p/rho)^(1/2)) (Sec. III, Fig. 3).
PAPER_BE_SLOPES = (30.0, 45.0)
#: Points of each theory curve in the figure.
CURVE_POINTS = 30


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def plan_jobs(n_scenes: int, jobs: int | None, np: int, n_cores: int | None = None) -> int:
    """How many scenes run at once: ``jobs``, or as many as the cores hold at ``np`` ranks each."""
    n_cores = cores() if n_cores is None else n_cores
    if isinstance(np, bool) or not isinstance(np, int) or np < 1:
        raise ParameterError("--np", np, "must be a positive integer (MPI ranks per scene)")
    if np > n_cores:
        raise ParameterError("--np", np, f"exceeds the {n_cores} cores of this machine (use `shearband slurm` for more)")
    if jobs is None:
        jobs = max(1, n_cores // np)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError("--jobs", jobs, "must be a positive integer")
    if jobs * np > n_cores:
        raise ParameterError("--jobs", jobs, f"times --np {np} exceeds the {n_cores} cores of this machine")
    return min(jobs, max(1, n_scenes))


#: Seconds between the progress lines of each scene's DEM run in a sweep.
PROGRESS_EVERY = 30.0


def _worker(scene: Scene, out: str, np: int) -> dict:
    from . import validate as V

    label = scene.name or scene.case

    def say(line):
        print(f"{label}: {line.strip()}", file=sys.stderr, flush=True)

    V._RunMonitor.EVERY = PROGRESS_EVERY   # this worker process's own copy
    res = V.validate(scene, out, np=np, progress=True, say=say)
    return res.row()


def run_sweep(scenes, *, root="out/validate", out="out/sweep", jobs=None, np: int = 1, say=None) -> dict:
    """Validate every scene (``jobs`` at a time, ``np`` ranks each), then :func:`gather` them."""
    from .validate import default_out

    scenes = list(scenes)
    if not scenes:
        raise ParameterError("scenes", None, "give at least one scene")
    if any(s.case == "SS" for s in scenes):
        from .ss_sweep import run_ss_sweep

        return run_ss_sweep(scenes, root=root, out=out, jobs=jobs, np=np, say=say)
    seen = {}
    for s in scenes:
        if s.hash in seen:
            raise ParameterError("scenes", s.name, f"is the same scene as {seen[s.hash]} (same hash)")
        seen[s.hash] = s.name
        if s.dem is None or s.case != "BB":
            raise ParameterError("scene", s.name, "needs a [dem] table and case BB (the DEM runs BB only)")
    n = plan_jobs(len(scenes), jobs, np)
    if say is None:
        def say(line):
            print(line, file=sys.stderr, flush=True)
    dirs = [default_out(s, root) for s in scenes]
    say(f"sweep of {len(scenes)} scenes, {n} at a time, {np} MPI rank(s) each")
    failed = []
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        futures = {pool.submit(_worker, s, str(d), np): (s, d) for s, d in zip(scenes, dirs)}
        done = 0
        for fut in cf.as_completed(futures):
            s, d = futures[fut]
            done += 1
            try:
                row = fut.result()
                say(f"[{done}/{len(scenes)}] {s.name}: s/p DEM {_f(row['dem_stress_ratio'])}, theory "
                    f"{_f(row['theory_stress_ratio'])} ({time.perf_counter() - t0:.0f} s)")
            except Exception as exc:  # noqa: BLE001 - one failed scene does not stop the others
                failed.append({"name": s.name, "folder": str(d), "error": f"{type(exc).__name__}: {exc}".splitlines()[0]})
                say(f"[{done}/{len(scenes)}] {s.name}: FAILED: {failed[-1]['error']}")
    ok_dirs = [d for d in dirs if str(d) not in {f["folder"] for f in failed}]
    res = gather(ok_dirs, out) if ok_dirs else {"rows": [], "markdown": "", "files": []}
    res["failed"] = failed
    res["jobs"] = n
    return res


def _f(x, spec=".4f"):
    return "-" if x is None or not math.isfinite(float(x)) else format(float(x), spec)


# ---------------------------------------------------------------------- band thickness
def band_thickness(y, u_over_U, delta, rate_fraction=BED_RATE_FRACTION, smooth=BED_SMOOTH) -> dict:
    """Bed and band thickness from a velocity profile across the gap (theory frame, 0..delta).

    ``y`` bin centres, ``u_over_U`` the DEM's u/U there.  The bed is the longest run of bins
    around the centre whose shear rate d(u/U)/dy is below ``rate_fraction / delta``.  Returns
    ``bed`` (its width), ``band`` (``(delta - bed)/2``) and ``has_bed``.
    """
    y = np.asarray(y, dtype=float)
    u = np.asarray(u_over_U, dtype=float)
    m = np.isfinite(y) & np.isfinite(u) & (y >= 0) & (y <= delta)
    y, u = y[m], u[m]
    if len(y) < 5 or not (delta > 0):
        raise ParameterError("profile", len(y), "needs at least 5 finite bins inside the gap")
    order = np.argsort(y)
    y, u = y[order], u[order]
    h = float(np.median(np.diff(y)))
    k = max(1, int(round(smooth / h)))
    if k > 1:
        kernel = np.ones(k) / k
        pad = np.pad(u, (k // 2, k - 1 - k // 2), mode="edge")
        u = np.convolve(pad, kernel, mode="valid")
    rate = np.abs(np.gradient(u, y))
    slow = rate < rate_fraction / delta
    centre = int(np.argmin(np.abs(y - delta / 2)))
    if not slow[centre]:
        return {"bed": 0.0, "band": delta / 2, "has_bed": False, "rate_threshold": rate_fraction / delta}
    lo = hi = centre
    while lo > 0 and slow[lo - 1]:
        lo -= 1
    while hi < len(y) - 1 and slow[hi + 1]:
        hi += 1
    bed = float(min(y[hi] + h / 2, delta) - max(y[lo] - h / 2, 0.0))
    return {"bed": bed, "band": (delta - bed) / 2, "has_bed": True, "rate_threshold": rate_fraction / delta}


# ---------------------------------------------------------------------- gather
def _row_of(folder: Path) -> dict:
    """One sweep row from a validate report folder, or from a bare DEM run folder."""
    from .validate import summary_row

    if (folder / "comparison.json").is_file() and (folder / "scene.toml").is_file():
        from dem import RunFolder

        scene = Scene.load(folder / "scene.toml")
        comp = json.loads((folder / "comparison.json").read_text())
        rf = RunFolder(folder / "run")
        summary = rf.summary if rf.complete else {}
        row = summary_row(scene, comp, summary, folder)
        fp = comp.get("figure_profiles") or {}
    elif (folder / "summary.json").is_file():
        from dem import RunFolder

        from .compare import compare_run

        rf = RunFolder.open(folder)
        c = compare_run(rf)
        comp = json.loads(_to_json(c.to_dict()))
        row = summary_row(rf.scene, comp, rf.summary, folder)
        fp = {k: np.asarray(v).tolist() for k, v in c.profiles.items()}
    else:
        raise ParameterError("RUN_DIR", str(folder), "is neither a validate report folder (comparison.json, "
                             "scene.toml) nor a DEM run folder (summary.json)")
    row["band"] = None
    if fp.get("y") and row.get("dem_thickness"):
        y = np.array([np.nan if v is None else v for v in fp["y"]], dtype=float)
        u = np.array([np.nan if v is None else v for v in fp["u_over_U"]], dtype=float)
        try:
            row["band"] = band_thickness(y, u, row["dem_thickness"])
        except ParameterError:
            row["band"] = None
    return row


def _to_json(obj) -> str:
    from .compare import to_json

    return to_json(obj)


def _group_key(row) -> tuple:
    return (row["case"], row.get("H"), row.get("psi"), row.get("scene_material"))


def gather(dirs, out, *, allow_missing: bool = False) -> dict:
    """Rows of every folder, a Markdown table, sweep.json and the figure sweep.png in ``out``."""
    from theory.fileio import atomic_write

    dirs = [Path(d) for d in dirs]
    if not dirs:
        raise ParameterError("RUN_DIR", None, "give at least one folder")
    from .ss_sweep import gather_ss, is_ss_folder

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
    out.mkdir(parents=True, exist_ok=True)
    rows.sort(key=lambda r: (str(_group_key(r)), r["U"]))
    curves = theory_curves(rows)
    md = markdown(rows, curves, missing)
    atomic_write(out / "sweep.md", md)
    atomic_write(out / "sweep.json", _to_json({"rows": rows, "missing": missing,
                                                    "theory": {k: v for k, v in curves.items()}}) + "\n")
    files = [str(out / "sweep.md"), str(out / "sweep.json")]
    if rows:
        plot(rows, curves, out / "sweep.png")
        files.append(str(out / "sweep.png"))
    return {"rows": rows, "missing": missing, "markdown": md, "files": files}


def theory_curves(rows) -> dict:
    """For each group of rows: the BB theory curve over their U range, and the BE curve at U/2
    (what each band of a bed-split BB flow sees), as lists; keyed by a label."""
    from theory import sweep

    groups = {}
    for r in rows:
        groups.setdefault(_group_key(r), []).append(r)
    out = {}
    for key, rs in groups.items():
        case, H, psi, mat = key
        e, eps, nus = mat
        Us = [r["U"] for r in rs]
        grid = list(np.geomspace(max(min(Us) * 0.5, 0.01), max(max(Us) * 1.5, 0.05), CURVE_POINTS))
        params = {"e": e, "epsilon": eps, "nu_s": nus}
        if psi is not None:
            params["psi"] = psi
        label = f"{case} H={H:g}" if H is not None else case
        sols = sweep(case, grid, **params, **({"H": H} if H is not None else {}))
        ok = [s for s in sols if s.converged]
        curve = {"U": [s.U for s in ok], "stress_ratio": [s.stress_ratio for s in ok],
                 "thickness": [s.thickness for s in ok]}
        if case == "BB":
            be = [s for s in sweep("BE", [u / 2 for u in grid], **params) if s.converged]
            curve["be_U"] = [2 * s.U for s in be]
            curve["be_band"] = [s.thickness for s in be]
            if len(be) >= 2:
                curve["be_slope_at_U"] = {f"{be[i].U:.4g}": (be[i + 1].thickness - be[i].thickness)
                                          / (be[i + 1].U - be[i].U) for i in range(0, len(be) - 1, max(1, len(be) // 5))}
        out[label] = curve
    return out


def markdown(rows, curves, missing=()) -> str:
    lines = ["# Sweep: DEM beside theory", "",
             "| scene | case | H | U | s/p DEM | s.e. | s/p theory | delta/d DEM | delta/d theory | "
             "band/d DEM (bed) | BE delta/d at U/2 | verdicts | in regime |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = r.get("band") or {}
        be = ""
        label = f"{r['case']} H={r['H']:g}" if r.get("H") is not None else r["case"]
        c = curves.get(label, {})
        if c.get("be_U"):
            be = _f(float(np.interp(r["U"], c["be_U"], c["be_band"], left=np.nan, right=np.nan)), ".3g")
        band = f"{_f(b.get('band'), '.3g')} ({_f(b.get('bed'), '.3g')})" if b.get("has_bed") else "no bed"
        verdicts = ", ".join(f"{k}: {v}" for k, v in (r.get("verdicts") or {}).items())
        lines.append(f"| {r['name']} | {r['case']} | {_f(r.get('H'), 'g') if r.get('H') is not None else '-'} | "
                     f"{r['U']:g} | {_f(r['dem_stress_ratio'])} | {_f(r['dem_stress_ratio_se'])} | "
                     f"{_f(r['theory_stress_ratio'])} | {_f(r['dem_thickness'], '.3f')} | "
                     f"{_f(r['theory_thickness'], '.3f')} | {band} | {be or '-'} | {verdicts} | "
                     f"{r.get('in_theory_regime')} |")
    bedded = [r for r in rows if (r.get("band") or {}).get("has_bed")]
    if len(bedded) >= 2:
        U = np.array([r["U"] / 2 for r in bedded])
        d = np.array([r["band"]["band"] for r in bedded])
        slope = float(np.polyfit(U, d, 1)[0])
        lines += ["", f"DEM band thickness against the band's velocity U/2, over the {len(bedded)} runs with a "
                  f"bed: slope {slope:.3g} d per (p/rho)^1/2; the paper states {PAPER_BE_SLOPES[0]:g} to "
                  f"{PAPER_BE_SLOPES[1]:g} for BE flows."]
    for label, c in curves.items():
        if c.get("be_slope_at_U"):
            lines += ["", f"Theory BE slope d(delta/d)/dU_band of one BE band ({label} range), at the band's "
                      "velocity U_band = U/2 = " +
                      ", ".join(f"{k}: {v:.3g}" for k, v in c["be_slope_at_U"].items())]
    if missing:
        lines += ["", "Missing or unfinished:", ""] + [f"- {m['folder']}: {m['error']}" for m in missing]
    lines += ["", "Band thickness: the bed is the central region whose shear rate is below "
              f"{BED_RATE_FRACTION:g} U/delta (u/U smoothed over {BED_SMOOTH:g} d); each band is (delta - bed)/2, "
              "beside the theory's BE thickness at U/2 (each band is sheared at U/2).", ""]
    return "\n".join(lines)


def plot(rows, curves, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from theory.fileio import save_figure

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    labels = list(curves)
    for k, label in enumerate(labels):
        col = f"C{k % 10}"
        c = curves[label]
        a1.plot(c["U"], c["stress_ratio"], "-", color=col, label=f"theory {label}")
        a2.plot(c["U"], c["thickness"], "-", color=col, label=f"theory {label}")
        rs = [r for r in rows if (f"{r['case']} H={r['H']:g}" if r.get("H") is not None else r["case"]) == label]
        U = [r["U"] for r in rs]
        a1.errorbar(U, [r["dem_stress_ratio"] for r in rs], yerr=[r["dem_stress_ratio_se"] or 0 for r in rs],
                    fmt="o", color=col, capsize=3, label=f"DEM {label}")
        a2.plot(U, [r["dem_thickness"] for r in rs], "o", color=col, label=f"DEM {label}")
        bed = [r for r in rs if (r.get("band") or {}).get("has_bed")]
        if bed:
            a2.plot(c.get("be_U", []), c.get("be_band", []), "--", color=col, label=f"theory BE band at U/2 ({label})")
            a2.plot([r["U"] for r in bed], [r["band"]["band"] for r in bed], "s", mfc="none", color=col,
                    label=f"DEM band beside a bed ({label})")
            Ub = np.array(sorted(r["U"] for r in bed))
            for slope, ls in zip(PAPER_BE_SLOPES, (":", "-.")):
                a2.plot(Ub, slope * Ub / 2, ls, color="0.5", lw=0.8, label=f"paper BE slope {slope:g} (through 0)")
    for a, yl in ((a1, "s/p"), (a2, r"$\delta/d$")):
        a.set_xlabel(r"$U/(p/\rho)^{1/2}$")
        a.set_ylabel(yl)
        a.set_xscale("log")
        a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        a.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        a.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        a.legend(fontsize=6)
    save_figure(fig, path)
