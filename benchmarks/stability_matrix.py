"""The stability matrix: the stiff and extreme cases of the theory and the DEM in one table.

    python benchmarks/stability_matrix.py [--out out/stability] [--no-dem] [--no-theory]

Theory: the cases of ``benchmarks/theory_extreme.py`` (run as it is, with ``--json``): each
solved as a user would, its status and, where converged, the largest relative difference of
s/p and delta to an independent solve_bvp transcription and to a finer re-solve.

DEM: the rows of ``benchmarks/dem_extreme.py`` (its ``table.json``; ``--run-dem-extreme`` runs it first);
and here, tiny runs (80 flowing spheres, 10 time units of production) at the edges of the DEM
settings -- soft and stiff contacts, a coarse time step, fast shear, a thin layer -- each
reported with whether it finished, whether it stayed in the regime of the theory (overlaps
below 1 %, no sphere through a wall, top wall in contact, steady state detected) and why not;
and the inputs the DEM refuses before any run.

Prints the Markdown table and writes ``stability.md`` and ``stability.json`` into ``--out``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import ROOT, parser, run_with_page
from theory.kit.files import atomic_write, make_folder
from theory.kit.numfmt import format_pm, num

HERE = Path(__file__).resolve().parent

TINY = {"case": "BB", "U": 1.0, "H": 5.0, "psi": "pi/4",
        "dem": {"wall_area": 16.0, "max_time": 10.0, "target_se": 0.05}}
#: (label, changes to the scene, changes to its [dem] table)
DEM_CASES = [
    ("DEM reference: k = 1e4 p d, dt = t_c/50, U = 1, H = 5", {}, {}),
    ("DEM soft contacts k = 1e2 p d", {}, {"stiffness": 1.0e2}),
    ("DEM stiff contacts k = 1e5 p d", {}, {"stiffness": 1.0e5}),
    ("DEM coarse time step dt = t_c/8", {}, {"timestep": 8.0}),
    ("DEM fast shear U = 6", {"U": 6.0}, {}),
    ("DEM thin layer H = 2", {"H": 2.0}, {}),
    ("DEM frictionless mu = 0 (epsilon = e)", {"mu": 0.0, "nu_s": 0.636}, {}),
]
DEM_REFUSED = [
    ("DEM of an EE scene", {"case": "EE", "U": 1.0}),
    ("DEM stiffness = 0", {**TINY, "dem": {**TINY["dem"], "stiffness": 0.0}}),
    ("DEM timestep = 1 (dt = t_c)", {**TINY, "dem": {**TINY["dem"], "timestep": 1.0}}),
]


def theory_rows() -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "theory.json"
        t = time.perf_counter()
        p = subprocess.run([sys.executable, str(HERE / "theory_extreme.py"), "--json", str(out)],
                           capture_output=True, text=True, cwd=ROOT, env={**os.environ, "SHEARBAND_NO_PAGE": "1"})
        if p.returncode != 0:
            return [{"part": "theory", "case": "benchmarks/theory_extreme.py", "outcome": "script failed",
                     "why": (p.stderr.strip().splitlines() or ["?"])[-1]}]
        rows = json.loads(out.read_text())
        print(f"theory_extreme.py: {len(rows)} cases in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    out_rows = []
    for r in rows:
        check = r.get("check") or {}
        numeric = {k: v for k, v in check.items() if isinstance(v, (int, float))}
        if r["status"] == "converged":
            outcome = "WRONG (disagrees with a check)" if r.get("wrong") else "converged"
            why = "; ".join(f"{k}: {v:.1e}" if isinstance(v, float) else f"{k}: {v}" for k, v in check.items())
            why = f"independent checks {why}" if why else "converged (no independent check)"
        else:
            outcome = f"not converged ({r['status']})"
            why = r.get("message", "")
        out_rows.append({"part": "theory", "case": r["case"], "outcome": outcome,
                         "numbers": f"s/p {num(r.get('stress_ratio'), '.5g')}, delta/d {num(r.get('thickness'), '.5g')}, "
                                    f"{r.get('nodes')} nodes, {num(r.get('time_ms'), '.0f')} ms",
                         "why": why, "max_check": max(numeric.values()) if numeric else None})
    return out_rows


def dem_script_rows(table: Path, run_it: bool) -> list[dict]:
    """Rows of benchmarks/dem_extreme.py's table.json (run it first when ``run_it``)."""
    script = HERE / "dem_extreme.py"
    if not script.exists():
        return [{"part": "DEM", "case": "benchmarks/dem_extreme.py", "outcome": "absent",
                 "numbers": "", "why": "the script is not in the repository; the DEM rows below are this script's"}]
    if run_it:
        p = subprocess.run([sys.executable, str(script), "--out", str(table.parent)], cwd=ROOT,
                           env={**os.environ, "SHEARBAND_NO_PAGE": "1"})
        if p.returncode != 0:
            return [{"part": "DEM", "case": "benchmarks/dem_extreme.py", "outcome": f"script exit {p.returncode}",
                     "numbers": "", "why": "see its output above"}]
    if not table.is_file():
        return [{"part": "DEM", "case": "benchmarks/dem_extreme.py", "outcome": "not run",
                 "numbers": "", "why": f"no {table}: run `python benchmarks/dem_extreme.py --out {table.parent}` "
                                      "(or this script with --run-dem-extreme) to add its rows"}]
    rows = []
    for r in json.loads(table.read_text()):
        bad = []
        if not (r.get("overlap") is not None and r["overlap"] <= 0.01):
            bad.append(f"max overlap {num(r.get('overlap'), '.3g')} d > 0.01 d")
        if r.get("solid") is not None and r["solid"] > 0.5:
            bad.append(f"solid-like fraction {num(r.get('solid'), '.2f')} > 0.5 (crystallised)")
        if not r.get("steady"):
            bad.append("no steady state detected")
        ok = bool(r.get("ok"))
        why = "all regime checks pass" if ok else ("; ".join(bad) or "top wall lost contact or a sphere escaped")
        rows.append({"part": "DEM (dem_extreme.py)", "case": f"k {r['stiffness']:.0e}, dt {r['dt']}, U {r['U']:g}, "
                     f"H {r['H']:g} ({r['case']})",
                     "outcome": "finished, in regime" if ok else "finished, OUT of regime",
                     "numbers": f"s/p {format_pm(r['sp'], r['se'])}, gap {num(r['gap'], '.3f')} d, "
                                f"{r['N']} spheres, {r['steps']} steps, {num(r['wall'], '.0f')} s, stop {r['stop']}",
                     "why": why})
    return rows


def dem_rows(out: Path) -> list[dict]:
    from dem import run
    from theory.kit.errors import ShearbandError
    from theory.kit.scene import Scene

    rows = []
    for label, changes, dem_changes in DEM_CASES:
        data = {**TINY, **changes, "dem": {**TINY["dem"], **dem_changes}, "name": "stab"}
        scene = Scene.from_mapping(data)
        t = time.perf_counter()
        try:
            s = run(scene, out / "runs", np=1, progress=False)
        except ShearbandError as exc:
            rows.append({"part": "DEM", "case": label, "outcome": "failed",
                         "numbers": f"{time.perf_counter() - t:.0f} s", "why": str(exc).splitlines()[0]})
            print(f"{label}: failed: {str(exc).splitlines()[0]}", file=sys.stderr)
            continue
        reg = s["regime"]
        bad = [k for k in ("overlap_ok", "escaped_none", "wall_in_contact", "steady_detected") if not reg[k]]
        outcome = "finished, in regime" if reg["in_theory_regime"] else "finished, OUT of regime"
        why = ("all regime checks pass" if not bad else "fails: " + ", ".join(bad)) + \
              f"; max overlap {reg['max_overlap']:.2g} d (limit {reg['overlap_limit']:g})"
        sp = s["stress_ratio"]
        rows.append({"part": "DEM", "case": label, "outcome": outcome,
                     "numbers": f"s/p {format_pm(sp['mean'], sp['se'])}, gap {s['gap']['mean']:.3f} d, "
                                f"{s['steps']} steps, {s['wall_time_s']:.0f} s",
                     "why": why})
        print(f"{label}: {outcome} ({time.perf_counter() - t:.0f} s)", file=sys.stderr)
    from dem.bb.deck import plan

    for label, data in DEM_REFUSED:
        try:
            plan(Scene.from_mapping(data))
            rows.append({"part": "DEM", "case": label, "outcome": "accepted", "numbers": "", "why": "not refused"})
        except ShearbandError as exc:
            rows.append({"part": "DEM", "case": label, "outcome": "refused before any run", "numbers": "",
                         "why": str(exc)})
    return rows


def markdown(rows) -> str:
    lines = ["| part | case | outcome | numbers | why |", "|---|---|---|---|---|"]
    for r in rows:
        cells = [str(r.get(k, "")).replace("|", "/").replace("\n", " ") for k in ("part", "case", "outcome",
                                                                                 "numbers", "why")]
        lines.append("| " + " | ".join(cells) + " |")
    n_th = [r for r in rows if r["part"] == "theory"]
    n_dem = [r for r in rows if r["part"].startswith("DEM") and r["outcome"] not in ("not run",) and r["outcome"] != "absent" and not r["outcome"].startswith("refused")]
    n_ref = [r for r in rows if r["part"].startswith("DEM") and r["outcome"].startswith("refused")]
    lines += ["", f"Theory: {sum(r['outcome'] == 'converged' for r in n_th)} of {len(n_th)} converged, "
              f"{sum(r['outcome'].startswith('WRONG') for r in n_th)} wrong. DEM: "
              f"{sum(r['outcome'] == 'finished, in regime' for r in n_dem)} of {len(n_dem)} runs finished in the regime "
              f"of the theory, {sum('OUT' in r['outcome'] for r in n_dem)} finished outside it, "
              f"{sum(r['outcome'] == 'failed' for r in n_dem)} failed; {len(n_ref)} bad inputs refused before any run."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = parser(__doc__, "out/stability", parts=True)
    ap.add_argument("--dem-table", default=str(ROOT / "runs" / "extreme" / "table.json"),
                    help="table.json of benchmarks/dem_extreme.py (default runs/extreme/table.json)")
    ap.add_argument("--run-dem-extreme", action="store_true", help="run benchmarks/dem_extreme.py first (long)")
    args = ap.parse_args(argv)
    out = make_folder(args.out)
    rows = []
    if not args.no_theory:
        rows += theory_rows()
    if not args.no_dem:
        rows += dem_script_rows(Path(args.dem_table), args.run_dem_extreme)
        rows += dem_rows(out)
    md = "# Stability matrix\n\n" + markdown(rows)
    print(md)
    atomic_write(out / "stability.md", md)
    atomic_write(out / "stability.json", json.dumps(rows, indent=1, default=str) + "\n")
    print(f"wrote {out / 'stability.md'}, {out / 'stability.json'}", file=sys.stderr)


if __name__ == "__main__":
    run_with_page("stability-matrix", "Numerical stability on stiff and extreme cases", main)
