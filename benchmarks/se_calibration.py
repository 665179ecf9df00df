"""Are the standard errors in summary.json honest?  A calibration against one long run.

    python benchmarks/se_calibration.py [--out runs/se-calibration] [--max-time 3000] [--np 2]
                                        [--scene inputs/validate-bb-small.toml]

One long production of a small scene (BB, H = 5, U = 1, psi = pi/4, a wall of 25 d^2, 125
flowing spheres; the scene of the tiny DEM tests) is cut into consecutive pieces of length L,
each as long as a production a user might run.  For s/p, the gap and the pressure on the top
wall the script prints, for each L:

- the true standard error of a piece's mean: the scatter (standard deviation) of the pieces'
  means about each other, which needs no model of the correlations;
- the root mean square of the standard errors that each piece reports for itself, by blocking
  alone (``dem.stats.blocked_se``) and by the estimator the harness uses
  (``dem.stats.estimate``: the larger of blocking and Geyer's initial monotone sequence);
- the same for s/p with control variates (``dem.stats.control_variates``: the series less its regression
  on the two wall pressures and the top wall's velocity, whose long-run means are known);
- how often two pieces' means differ by more than 3 and 2 of their combined reported standard
  errors (for honest errors and Gaussian means: 0.27 % and 4.6 %);
- the median effective number of samples n / tau of a piece, and how many pieces the summary
  would flag ``se_reliable`` (blocking levelled off and n_eff >= 50).

``--scene`` takes another scene instead (its production then runs for ``--max-time`` whatever
its own ``target_se``; its page is docs/results/se-calibration-<scene file name>.md).  The run
folder is reused when it is already complete.  A long run crosses the periodic boundary more
than 512 times (it is also the check that the deck's image-flag reset works).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, parser, run_with_page
from dem import RunFolder, run, stats
from dem.bb.policy import wall_controls
from dem.bb.policy import wall_series as _series
from theory.kit.scene import Scene

PIECES = (30.0, 60.0, 100.0, 200.0)
SERIES = {"s_over_p": "s/p", "gap": "gap", "p_top": "p top"}


def scene(max_time: float, path=None) -> Scene:
    if path is None:
        return Scene.from_mapping({"name": "se-calibration", "case": "BB", "U": 1.0, "H": 5.0, "psi": "pi/4",
                                   "dem": {"wall_area": 25.0, "max_time": max_time, "target_se": 1e-6}})
    base = Scene.load(path).to_dict()
    base["dem"] = {**base.get("dem", {}), "max_time": max_time, "target_se": 1e-6}
    return Scene.from_mapping({**base, "name": f"se-calibration-{base.get('name') or base['case']}"})


def _shown(path: Path) -> str:
    """A path as printed: relative to the checkout where it lies in it (no machine path on a page)."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def calibrate(x: np.ndarray, n_piece: int, controls=None, known=None) -> dict:
    pieces = [x[i:i + n_piece] for i in range(0, len(x) - n_piece + 1, n_piece)]
    if controls is not None:
        pieces = [stats.control_variates(x[i:i + n_piece], controls[i:i + n_piece], known)
                  for i in range(0, len(x) - n_piece + 1, n_piece)]
    means = np.array([p.mean() for p in pieces])
    out = {"pieces": len(pieces), "true_se": float(means.std(ddof=1))}
    for name, fn in (("blocking", stats.blocked_se), ("estimate", stats.estimate)):
        est = [fn(p) for p in pieces]
        se = np.array([e.se for e in est])
        i, j = np.triu_indices(len(pieces), 1)
        z = np.abs(means[i] - means[j]) / np.hypot(se[i], se[j])
        out[name] = {"rms_se": float(np.sqrt(np.mean(se ** 2))), "pairs_over_3": float(np.mean(z > 3)),
                     "pairs_over_2": float(np.mean(z > 2))}
        if name == "estimate":
            out["median_n_eff"] = float(np.median([e.n_eff for e in est]))
            out["flagged_reliable"] = float(np.mean([e.reliable for e in est]))
    return out


def main(argv=None) -> int:
    ap = parser(__doc__, str(ROOT / "runs" / "se-calibration"), brief=True, np=True)
    ap.add_argument("--max-time", type=float, default=3000.0)
    ap.add_argument("--scene", default=None, help="a scene TOML instead of the tiny test scene")
    args = ap.parse_args(argv)
    sc = scene(args.max_time, args.scene)
    t0 = time.monotonic()
    s = run(sc, args.out, np=args.np, progress=True)
    folder = args.out / f"{sc.name}-{sc.short_hash}"
    print(f"run: {_shown(folder)}  production {s['t_production']:.0f} time units, wall time {s['wall_time_s']:.0f} s "
          f"(this call {time.monotonic() - t0:.0f} s); stop reason {s['stop_reason']}")
    w = RunFolder(folder).table("walls.dat")
    ser = _series(w, s["wall_area"])
    m = ser["t"] > s["t_steady"] + 1e-9
    dt_row = float(np.median(np.diff(ser["t"][m])))
    result = {"run": str(folder), "t_production": s["t_production"], "row_interval": dt_row, "series": {}}
    print("\n| series | L | pieces | true s.e. | blocking: rms s.e. | >3 | >2 | estimate: rms s.e. | >3 | >2 "
          "| median n_eff | se_reliable |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    controls, known = wall_controls(ser, m)
    for key, label in {**SERIES, "s_over_p_cv": "s/p, control variates"}.items():
        x = np.asarray(ser["s_over_p" if key == "s_over_p_cv" else key])[m]
        result["series"][key] = {}
        for L in PIECES:
            n = int(round(L / dt_row))
            if len(x) < 4 * n:
                continue
            c = calibrate(x, n, controls, known) if key == "s_over_p_cv" else calibrate(x, n)
            result["series"][key][f"{L:g}"] = c
            b, e = c["blocking"], c["estimate"]
            print(f"| {label} | {L:g} | {c['pieces']} | {c['true_se']:.4f} | {b['rms_se']:.4f} | "
                  f"{100 * b['pairs_over_3']:.1f} % | {100 * b['pairs_over_2']:.1f} % | {e['rms_se']:.4f} | "
                  f"{100 * e['pairs_over_3']:.1f} % | {100 * e['pairs_over_2']:.1f} % | {c['median_n_eff']:.0f} | "
                  f"{100 * c['flagged_reliable']:.0f} % |")
    out = args.out / f"{sc.name}.json"
    out.write_text(json.dumps(result, indent=1))
    print(f"\nwrote {_shown(out)}")
    return 0


if __name__ == "__main__":
    given = sys.argv[sys.argv.index("--scene") + 1] if "--scene" in sys.argv[:-1] else None
    name = "se-calibration" + (f"-{Path(given).stem}" if given else "")   # one page per scene
    run_with_page(name, "Are the standard errors honest?" + (f" ({Path(given).stem})" if given else ""), main)
