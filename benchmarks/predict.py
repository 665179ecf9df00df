"""The prediction test: calibrate the bulk on homogeneous shear and the walls on some BB runs, then
predict BB scenes the fit never saw, before comparing with their DEM runs.

    python benchmarks/predict.py --runs runs/ss runs/bb --mu 0.5 [--ss-I 0.05 0.1 0.2 0.4] [--walls-H 5 20]
                                 [--out out/predict-mu05] [--results docs/prediction-mu05.md]

It finds the finished run folders below the folders ``--runs`` (any folder holding a summary.json):

* the bulk set: SS runs of friction ``--mu`` at the inertial numbers ``--ss-I`` with
  ``--ss-n`` spheres (default 500);
* the wall set: BB runs of that friction at U = 1 and the hold-ups ``--walls-H``;
* the targets: every other BB run of that friction and of the wall set's build.

Then ``shearband calibrate BULK... --walls WALLS... --out OUT/cal`` (with its defaults), and for
each target, from one extraction of its dumps: the DEM's s/p (wall tractions) and delta/d, the
paper's theory, the calibrated bulk alone (Eqs. 11-12 at the walls), and the calibrated bulk with
the wall law, each with the core RMS of nu, u/U and T^(1/2) (``comparison.bb.compare``), the theory's
s/p standard error propagated from model.toml's covariance where the model has one.  Last, the
wall law left out one BB run at a time (fitted on the others of the wall set and the targets),
predicting that run.  Writes the results page ``--results`` (date, machine, commands, tables).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

from benchmarks.common import ROOT

LABELS = ("paper", "calibrated bulk", "calibrated bulk + wall law")


def find_runs(root: Path) -> list:
    from dem.runfolder import RunFolder
    from theory.kit.errors import ShearbandError

    out = []
    for summary in sorted(root.rglob("summary.json")):
        try:
            out.append(RunFolder.open(summary.parent))
        except ShearbandError as exc:   # a folder the harness cannot read is listed, not fatal
            print(f"skipped {summary.parent}: {exc}", file=sys.stderr)
    return out


def _close(a, b, tol=1e-9):
    return a is not None and b is not None and abs(float(a) - float(b)) <= tol


def select(runs, args):
    from theory.walllaw import same_build, wall_build

    mu = args.mu
    ss = [rf for rf in runs if rf.scene.case == "SS" and _close(rf.scene.mu, mu)
          and rf.scene.dem.n_spheres == args.ss_n and any(_close(rf.scene.I, x) for x in args.ss_I)]
    bb = [rf for rf in runs if rf.scene.case == "BB" and _close(rf.scene.mu, mu)]
    walls = [rf for rf in bb if _close(rf.scene.U, 1.0) and any(_close(rf.scene.H, h) for h in args.walls_H)]
    if not walls:
        raise SystemExit(f"predict: no BB runs of mu = {mu} at U = 1 and H in {args.walls_H} below "
                         f"{', '.join(map(str, args.runs))}")
    build = wall_build(walls[0].scene)
    walls = [rf for rf in walls if same_build(wall_build(rf.scene), build)]
    targets = [rf for rf in bb if rf not in walls and same_build(wall_build(rf.scene), build)]
    ss.sort(key=lambda rf: rf.scene.I)
    walls.sort(key=lambda rf: rf.scene.H)
    targets.sort(key=lambda rf: (rf.scene.H, rf.scene.U))
    return ss, walls, targets


def calibrate(ss, walls, out: Path) -> tuple:
    cmd = [sys.executable, "-m", "comparison.cli.main", "calibrate", *[str(rf.path) for rf in ss],
           "--walls", *[str(rf.path) for rf in walls], "--out", str(out), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        raise SystemExit(f"predict: calibrate failed: {r.stderr.strip()}")
    shown = "shearband calibrate " + " ".join(_rel(rf.path) for rf in ss) + " --walls " + \
        " ".join(_rel(rf.path) for rf in walls) + f" --out {_rel(out)}"
    return json.loads(r.stdout), shown


def _rel(p) -> str:
    p = Path(p).resolve()
    try:
        return str(p.relative_to(Path.cwd().resolve()))
    except ValueError:
        return p.name


def run_command(rf) -> str:
    """The ``shearband dem run`` call that makes this run folder (from its scene)."""
    from theory.kit.scene import Scene

    s = rf.scene
    out = _rel(rf.path.parent)
    if s.case == "SS":
        extra = "" if s.mu in (0.1, 0.5) else f" --nu-s {s.nu_s:g}"
        return (f"shearband dem run --case SS --I {s.I:g} --mu {s.mu:g}{extra} --n-spheres {s.dem.n_spheres} "
                f"--target-se {s.dem.target_se:g} --np 1 --out {out}")
    src = ROOT / "inputs" / f"{s.name}.toml"
    if src.is_file():
        base = Scene.load(src)
        flags = "".join(f" --{k} {getattr(s, k):g}" for k in ("U", "H") if getattr(s, k) != getattr(base, k))
        return f"shearband dem run inputs/{s.name}.toml{flags} --np 1 --out {out}"
    return f"(scene {s.name}: {rf.path / 'scene.toml'})"


def predictions(rf, spec):
    """The DEM against the three theories for one BB run, from one extraction of its dumps:
    {label: Comparison or None}, the calibrated theories' s/p errors, and the run's wall points
    (measured once, in the paper's comparison)."""
    from comparison.bb.compare import compare_run
    from comparison.bb.walllaw import points_of
    from comparison.measure.extract import extract_run
    from theory import solve, solve_scene
    from theory.uncertainty import solution_se

    prof = extract_run(rf)
    bulk = dataclasses.replace(spec, walls=None)
    specs = {"calibrated bulk": bulk, "calibrated bulk + wall law": spec}
    sols = {"paper": solve_scene(rf.scene)} | {label: solve(rf.scene.case, rf.scene.U, **sp.solve_kwargs(rf.scene))
                                               for label, sp in specs.items()}
    ses = {label: solution_se(sp, rf.scene) for label, sp in specs.items()}
    out = {label: compare_run(rf, prof, solution=sol, walls=label == "paper",
                              theory_se=ses.get(label) or None) if sol.converged else None
           for label, sol in sols.items()}
    if out["paper"] is None:
        raise SystemExit(f"predict: the paper's theory did not converge for {rf.path.name}")
    return out, ses, points_of(rf, out["paper"])


def _row(c, q):
    return next(r for r in c.rows if r["quantity"] == q)


def _pct(x):
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:+.1f} %"


def leave_one_out(spec, points_by_run, runs):
    """s/p of each BB run with the calibrated bulk and a wall law fitted on the other runs' walls."""
    from comparison.bb.walllaw import fit_wall_law
    from theory import solve

    rows = []
    for rf in runs:
        others = [p for name, pts in points_by_run.items() if name != rf.path.name for p in pts]
        if len({p.run for p in others}) < 2:
            continue
        fit = fit_wall_law(others, spec.walls.build)
        kw = spec.solve_kwargs(rf.scene) | {"wall_law": fit.law}
        sol = solve(rf.scene.case, rf.scene.U, **kw)
        dem = rf.stress_ratio()
        rows.append((rf, dem, sol.stress_ratio if sol.converged else math.nan, fit))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=Path, nargs="+", default=[Path("runs/ss"), Path("runs/bb")],
                    help="folders searched for run folders (default runs/ss runs/bb)")
    ap.add_argument("--mu", type=float, default=0.5, help="friction of the runs (default 0.5)")
    ap.add_argument("--ss-I", dest="ss_I", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.4])
    ap.add_argument("--ss-n", dest="ss_n", type=int, default=500, help="spheres of the SS runs (default 500)")
    ap.add_argument("--walls-H", dest="walls_H", type=float, nargs="+", default=[5.0, 20.0])
    ap.add_argument("--out", type=Path, default=None, help="calibration folder (default out/predict-muMU)")
    ap.add_argument("--results", type=Path, default=None, help="results page (default docs/prediction-muMU.md)")
    args = ap.parse_args(argv)
    tag = "mu" + f"{args.mu:g}".replace(".", "")   # mu05, mu0, mu01
    out = args.out or Path("out") / f"predict-{tag}"
    results = args.results or ROOT / "docs" / f"prediction-{tag}.md"

    from theory import modelfile
    from theory.kit.numfmt import format_pm

    ss, walls, targets = select([rf for root in args.runs for rf in find_runs(root)], args)
    print(f"bulk: {len(ss)} SS runs; walls: {len(walls)} BB runs; targets: {len(targets)} BB runs", flush=True)
    cal, cal_cmd = calibrate(ss, walls, out / "cal")
    spec = modelfile.load(out / "cal" / "model.toml")
    L = [f"# Prediction test, mu = {args.mu:g}", "",
         f"Written by `python benchmarks/predict.py --runs {' '.join(_rel(r) for r in args.runs)} --mu {args.mu:g}` on "
         f"{datetime.date.today().isoformat()} ({platform.machine()}, {os.cpu_count()} cores, Python "
         f"{platform.python_version()}).", "",
         "## Calibration", "", "```sh", cal_cmd, "```", ""]
    f = spec.fit
    L.append("Bulk: " + ", ".join(f"{n} = {format_pm(v, e)}" for n, v, e in
                                  zip(f.get("parameters", []), f.get("values", []), f.get("se", [])))
             + f"; chi2/dof = {f.get('chi2_reduced', math.nan):.3g}.")
    L.append("")
    L += (out / "cal" / "walls.md").read_text().splitlines()
    L += ["", "Runs (every folder's scene is in its scene.toml):", "",
          "| role | run | case | I or H, U |", "|---|---|---|---|"]
    for role, group in (("bulk", ss), ("walls", walls), ("target", targets)):
        for rf in group:
            s = rf.scene
            what = f"I = {s.I:g}" if s.case == "SS" else f"H = {s.H:g}, U = {s.U:g}"
            L.append(f"| {role} | {rf.path.name} | {s.case} | {what} |")
    L += ["", "The runs were made by (one rank each, two at a time on the 2 cores):", "", "```sh"]
    L += [run_command(rf) for rf in ss + walls + targets]
    L += ["```", "", "## Predictions of scenes the fit never saw", "",
          "Distances as `shearband compare` gives them: (DEM - theory)/theory for s/p and delta/d, RMS "
          "differences over the core (more than 2 d from either wall) for nu and u/U, RMS relative difference "
          "for T^1/2; z is (DEM - theory) over both standard errors combined, the theory's propagated from "
          "model.toml's covariance (`theory.uncertainty`).", "",
          "| run | H | U | theory | s/p | s/p distance | z | delta/d distance | nu RMS | u/U RMS | T^1/2 RMS |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    points = {}
    for rf in targets + walls:
        print(f"predicting {rf.path.name}", flush=True)
        comps, ses, points[rf.path.name] = predictions(rf, spec)
        first = next(c for c in comps.values() if c is not None)
        dem = _row(first, "s/p")
        L.append(f"| {rf.path.name} | {rf.scene.H:g} | {rf.scene.U:g} | DEM | {format_pm(dem['dem'], dem['dem_se'])} |"
                 f" | | | | | |")
        for label in LABELS:
            c = comps.get(label)
            if c is None:
                L.append(f"| | | | {label} | no solution | | | | | | |")
                continue
            sp, dl = _row(c, "s/p"), _row(c, "delta/d")
            se = ses.get(label, {}).get("stress_ratio") if label in ses else 0.0
            z = (sp["theory"] - sp["dem"]) / math.hypot(sp["dem_se"] or 0.0, se or 0.0)
            L.append(f"| | | | {label} | {format_pm(sp['theory'], se) if se else format(sp['theory'], '.4f')} | {_pct(sp['distance'])} | {z:+.1f} | "
                     f"{_pct(dl['distance'])} | {_row(c, 'nu (core)')['distance']:.3f} | "
                     f"{_row(c, 'u/U (core)')['distance']:.3f} | {_row(c, 'T^1/2 (core)')['distance']:.3f} |")
    L += ["", "(The wall runs are listed last: the law was fitted to them, so they are not predictions.)", "",
          "## Leave one out over the BB runs", "",
          "The wall law fitted on the walls of every other BB run of this build, the calibrated bulk, "
          "predicting the one left out; distance (DEM - theory)/theory.", "",
          "| left out | H | U | DEM s/p | predicted | distance | law: slip_coeff, slip_exponent; dissipation_coeff, dissipation_exponent |",
          "|---|---|---|---|---|---|---|"]
    for rf, dem, pred, fit in leave_one_out(spec, points, walls + targets):
        law = fit.law
        L.append(f"| {rf.path.name} | {rf.scene.H:g} | {rf.scene.U:g} | {format_pm(*dem)} | {pred:.4f} | "
                 f"{_pct(dem[0] / pred - 1)} | {law.slip_coeff:.3g}, {law.slip_exponent:.3g}; "
                 f"{law.dissipation_coeff:.3g}, {law.dissipation_exponent:.3g} |")
    results.write_text("\n".join(L) + "\n")
    print(f"wrote {results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
