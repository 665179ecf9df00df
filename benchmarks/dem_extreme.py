"""Stiff and extreme DEM cases, as a table.

    python benchmarks/dem_extreme.py [--out runs/extreme] [--wall-area 25] [--max-time 60] [--only stiffness,dt,U,H]

Base case: BB, psi = pi/4, e = 0.7, mu = 0.5, H = 10, U = 1, k/(p d) = 1e4, dt = t_c/50, a wall
of 25 d^2 (about 250 flowing spheres), production until 2 % on s/p or 60 time units.  One
parameter is varied at a time: stiffness k/(p d) 1e3 .. 1e6 (does s/p converge to a rigid
limit, at what cost), time step t_c/20 .. t_c/100, U 0.1 .. 5, H 5 .. 50.  Each row says whether
the run is in the regime the theory describes: overlaps below 1 % of d, no crystallisation
(solid-like fraction below 0.5), the top wall in contact, steady state detected.
"""

from __future__ import annotations

import json
import math
import time

from benchmarks.common import ROOT, parser, run_with_page
from dem import run
from theory.kit.files import make_folder
from theory.kit.scene import Scene

VARIANTS = {
    "stiffness": [("stiffness", v) for v in (1e3, 1e5, 1e6)],
    "dt": [("timestep", v) for v in (20.0, 100.0)],
    "U": [("U", v) for v in (0.1, 0.3, 3.0, 5.0)],
    "H": [("H", v) for v in (5.0, 20.0, 50.0)],
}


def scene_for(key, value, wall_area, max_time, target):
    d = {"case": "BB", "U": 1.0, "H": 10.0, "psi": "pi/4", "e": 0.7, "mu": 0.5,
         "dem": {"wall_area": wall_area, "max_time": max_time, "target_se": target}}
    if key in ("U", "H"):
        d[key] = value
    elif key is not None:
        d["dem"][key] = value
    label = "base" if key is None else f"{key}={value:g}"
    return label, Scene.from_mapping({**d, "name": "extreme-" + label.replace("=", "").replace("+", "")})


def main(argv=None):
    ap = parser(__doc__, str(ROOT / "runs" / "extreme"), brief=True, np=True)
    ap.add_argument("--wall-area", type=float, default=25.0)
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--target-se", type=float, default=0.02)
    ap.add_argument("--only", default="stiffness,dt,U,H")
    args = ap.parse_args(argv)
    cases = [(None, None)]
    for group in args.only.split(","):
        cases += VARIANTS[group.strip()]
    rows = []
    hdr = ("| case | k/(p d) | dt | U | H | N | s/p | se | gap | p_top | max overlap | solid frac | steady | in regime "
           "| stop | t_prod | steps | wall s |")
    print(hdr)
    print("|" + "---|" * (hdr.count("|") - 1))
    for key, value in cases:
        label, scene = scene_for(key, value, args.wall_area, args.max_time, args.target_se)
        t0 = time.monotonic()
        s = run(scene, args.out, np=args.np, progress=False)
        wall = time.monotonic() - t0
        r, sp = s["regime"], s["stress_ratio"]
        row = {"case": label, "stiffness": scene.dem.stiffness, "dt": f"t_c/{scene.dem.timestep:g}", "U": scene.U,
               "H": scene.H, "N": s["n_flow"], "sp": sp["mean"], "se": sp["se"], "gap": s["gap"]["mean"],
               "p_top": s["pressure_measured"]["top"]["mean"], "overlap": r["max_overlap"],
               "solid": r["solid_fraction"], "steady": r["steady_detected"], "ok": r["in_theory_regime"],
               "stop": s["stop_reason"], "t_prod": s["t_production"], "steps": s["steps"],
               "wall": s["wall_time_s"] if s["wall_time_s"] else wall}
        rows.append(row)
        print(f"| {label} | {row['stiffness']:.0e} | {row['dt']} | {row['U']:g} | {row['H']:g} | {row['N']} | "
              f"{row['sp']:.4f} | {row['se']:.4f} | {row['gap']:.3f} | {row['p_top']:.4f} | {row['overlap']:.2e} | "
              f"{row['solid']:.3f} | {'yes' if row['steady'] else 'no'} | {'yes' if row['ok'] else 'NO'} | "
              f"{row['stop']} | {row['t_prod']:.1f} | {row['steps']} | {row['wall']:.0f} |", flush=True)
    (make_folder(args.out) / "table.json").write_text(json.dumps(rows, indent=1, default=str))
    # the rigid limit: does s/p change beyond its error between the two stiffest runs?
    stiff = sorted([r for r in rows if r["U"] == 1.0 and r["H"] == 10.0 and r["dt"] == "t_c/50"], key=lambda r: r["stiffness"])
    if len(stiff) >= 2:
        a, b = stiff[-2], stiff[-1]
        z = (b["sp"] - a["sp"]) / math.hypot(a["se"], b["se"])
        print(f"\nrigid limit: s/p at k = {a['stiffness']:.0e} and {b['stiffness']:.0e} differ by {z:+.2f} standard errors; "
              f"cost per simulated time grows as sqrt(k): {b['steps'] / max(a['steps'], 1):.2f}x the steps")


if __name__ == "__main__":
    run_with_page("dem-extreme", "DEM on stiff and extreme cases", main)
