"""Are the production errors of an SS run honest?  One long run cut into windows of strain W.

    python benchmarks/ss_wander.py RUN_DIR...

The run folders are long SS productions, such as the one made by

    shearband dem run --case SS --I 0.1 --mu 0.5 --n-spheres 500 --target-se 0.004 --max-strain 12 --np 1 --out runs/ss-long

(production up to its 12-strain limit).  Its steady part (from the production start) is cut into
consecutive windows of W = 0.5, 1, 2 and 3 strains, as long as the productions of the shipped
SS runs (1 to 3 strains).  For nu, T and s/p the script prints the scatter of the window means
(their sample standard deviation: the true error of one window's mean, without any model of
the correlations) beside the root mean square of the errors each window reports for itself,
by the estimator of summary.json (``dem.stats.estimate``), and for nu also the height
controller's wander floor of the steady test (``dem.ss.policy.nu_wander_se``).  A ratio of
scatter to reported error above 1 means the reported errors are too small.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.common import finished_runs, run_with_page
from dem import stats
from dem.runfolder import read_table
from dem.ss.deck import DIAG_COLUMNS
from dem.ss.policy import nu_wander_se, ratio_estimate, series

WINDOWS = (0.5, 1.0, 2.0, 3.0)


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def windows(folder: Path, s: dict) -> list[dict]:
    """Per window length: the scatter of the window means of nu, T, s/p and their reported errors
    (``s`` the run's summary)."""
    rate = s["shear_rate"]["mean"]
    ss = series(folder)
    diag = read_table(folder / "diag.dat", DIAG_COLUMNS)   # as the SS summary reads it
    t_nu, nu = diag[:, 1], diag[:, 3]
    t, pyy, pxy, T = ss["time"], ss["Pyy"], ss["Pxy"], ss["T"]
    start = s["t_steady"] * rate
    end = min(t_nu.max(), t.max()) * rate
    rows = []
    for W in WINDOWS:
        edges = np.arange(start, end + 1e-9, W)
        got = {"nu": [], "nu_se": [], "nu_floor": [], "T": [], "T_se": [], "sp": [], "sp_se": []}
        for lo, hi in zip(edges[:-1], edges[1:]):
            kn = (t_nu * rate >= lo) & (t_nu * rate < hi)
            ks = (t * rate >= lo) & (t * rate < hi)
            e_nu = stats.estimate(nu[kn])
            got["nu"].append(e_nu.mean)
            got["nu_se"].append(e_nu.se)
            got["nu_floor"].append(nu_wander_se(nu[kn], pyy[ks], W))
            e_T = stats.estimate(T[ks])
            got["T"].append(e_T.mean)
            got["T_se"].append(e_T.se)
            e_sp = ratio_estimate(-pxy[ks], pyy[ks])   # the summary's s/p and its error
            got["sp"].append(e_sp["mean"])
            got["sp_se"].append(e_sp["se"])
        if len(got["nu"]) < 3:
            continue
        rows.append({"W": W, "n": len(got["nu"]), **{k: np.array(v) for k, v in got.items()}})
    return rows


def main() -> None:
    for rf in finished_runs(__doc__, "SS"):
        s, scene = rf.summary, rf.scene
        print(f"\n## {rf.path.name}: I = {scene.I:g}, mu = {scene.mu:g}, {s['n_spheres']} spheres, production "
              f"{s['strain_production']:.2f} strains\n")
        print(f"Its summary: nu = {s['volume_fraction']['mean']:.5f} ± {s['volume_fraction']['se']:.5f}, "
              f"T = {s['temperature']['mean']:.3e} ± {s['temperature']['se']:.1e}, "
              f"s/p = {s['stress_ratio']['mean']:.4f} ± {s['stress_ratio']['se']:.4f}.\n")
        print("| W (strain) | windows | nu: scatter | reported | wander floor | scatter/reported | "
              "T: scatter | reported | scatter/reported | s/p: scatter | reported | scatter/reported |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for w in windows(rf.path, s):
            sn, rn = np.std(w["nu"], ddof=1), rms(w["nu_se"])
            sT, rT = np.std(w["T"], ddof=1), rms(w["T_se"])
            ss_, rs = np.std(w["sp"], ddof=1), rms(w["sp_se"])
            print(f"| {w['W']:g} | {w['n']} | {sn:.5f} | {rn:.5f} | {rms(w['nu_floor']):.5f} | {sn / rn:.2f} | "
                  f"{sT:.2e} | {rT:.2e} | {sT / rT:.2f} | {ss_:.4f} | {rs:.4f} | {ss_ / rs:.2f} |")
    print("\nScatter: the sample standard deviation of the window means; reported: the rms of the windows' own "
          "errors (dem.stats.estimate, as in summary.json); wander floor: dem.ss.policy.nu_wander_se over the window.")


if __name__ == "__main__":
    run_with_page("ss-wander", "SS production errors against one long run", main)
