"""How much of a BB run is start-up, and how much of it the steady-state test needs: replayed on
finished runs.

    python benchmarks/bb_startup.py RUN_DIR...        (e.g. runs/bb/*)

For every finished BB run folder: the preparation (compaction at rest, up to the shear start),
the shear to steady state and the production, in time units and as shares of the run; then the
steady-state test of the harness (``dem.stats.steady_since`` on s/p and the gap, windows of
``dem.bb.policy.steady_window(U, H)``) replayed from the walls.dat rows with the windows as they
are (x 1, which gives back about the run's own production start: the run decides at segment
boundaries) and shortened (x 1/2, x 1/4).  A replayed start is the end of the second of its two
windows.  Where it is earlier than the run's own, the rows between the two starts (the part of
the start-up the shorter windows would count as production) are compared with the run's own
production: their mean s/p against the production's, in combined standard errors (z; the
errors from ``dem.stats.estimate``), and the production time that start-up would save.  A z
beyond 2 says the rows are still a transient and the shorter windows would bias s/p.

No LAMMPS: the replay is a pure function of the tables.
"""

from __future__ import annotations

import numpy as np

from benchmarks.common import finished_runs, run_with_page
from dem import stats
from dem.bb.policy import steady_window, wall_series
from dem.runfolder import RunFolder

FACTORS = (1.0, 0.5, 0.25)


def replay(rf: RunFolder) -> dict:
    s, scene = rf.summary, rf.scene
    ser = wall_series(rf.table("walls.dat"), s["wall_area"])
    t, sp, gap = np.asarray(ser["t"]), np.asarray(ser["s_over_p"]), np.asarray(ser["gap"])
    t0, t_own = s["t_shear_begin"], s["t_steady"]
    t_end = t_own + s["t_production"]
    prod = t > t_own + 1e-9
    own = stats.estimate(sp[prod])
    W = steady_window(scene.U, scene.H)
    rows = {"name": rf.path.name, "H": scene.H, "U": scene.U, "mu": scene.mu, "prep": t0, "shear": t_own - t0,
            "production": s["t_production"], "window": W, "replays": []}
    for f in FACTORS:
        start = stats.steady_since(t[t < t_end], [sp[t < t_end], gap[t < t_end]], f * W, t0)
        if start is None:
            rows["replays"].append({"factor": f, "start": None})
            continue
        t_new = start + 2 * f * W
        extra = (t > t_new) & (t <= t_own)
        z = None
        if t_own - t_new >= f * W and extra.sum() >= 2 * stats.MIN_BLOCKS:
            e = stats.estimate(sp[extra])
            z = (e.mean - own.mean) / np.hypot(e.se, own.se)
        rows["replays"].append({"factor": f, "start": t_new, "saved": t_own - t_new, "z": z})
    return rows


def main() -> None:
    found = [replay(rf) for rf in finished_runs(__doc__, "BB")]
    print("| run | H | U | mu | preparation | shear to steady | production | start-up share | window | "
          + " | ".join(f"x {f:g}: start, saved, z(s/p)" for f in FACTORS) + " |")
    print("| --- " * (9 + len(FACTORS)) + "|")
    total_start = total = 0.0
    for r in found:
        run = r["prep"] + r["shear"] + r["production"]
        total_start += r["prep"] + r["shear"]
        total += run
        cells = []
        for x in r["replays"]:
            if x["start"] is None:
                cells.append("not steady")
                continue
            z = "-" if x["z"] is None else f"{x['z']:+.2f}"
            cells.append(f"{x['start']:.1f}, {x['saved']:+.1f}, {z}")
        print(f"| {r['name']} | {r['H']:g} | {r['U']:g} | {r['mu']:g} | {r['prep']:.1f} | {r['shear']:.1f} | "
              f"{r['production']:.1f} | {100 * (r['prep'] + r['shear']) / run:.1f} % | {r['window']:.1f} | "
              + " | ".join(cells) + " |")
    print(f"\nStart-up (preparation and shear to steady state) over all {len(found)} runs: "
          f"{100 * total_start / total:.1f} % of their simulated time.")
    print("Times in time units d (rho/p)^(1/2), from the run's start; start: the replayed production start; saved: "
          "the run's own start less it (production time the start-up would give); z: the rows between the two starts "
          "against the run's production, in combined standard errors ('-': less than a window of rows).")


if __name__ == "__main__":
    run_with_page("bb-startup", "BB start-up: what the steady-state test needs", main)
