"""Are the errors of SS runs honest?  Independent runs of the same state point, side by side.

    python benchmarks/ss_repeat.py RUN_DIR...

The run folders are SS runs; those of the same state point (the same I, material, contact
model and number of spheres), made with different seeds (a different target_se or max_strain
gives a different scene hash and so a different seed), form the pairs: here the 1000-sphere
sets at 1 % and at 0.5 % target error of s/p (runs/superseded/ssset-1pc and runs/ssset,
docs/findings.md).  For s/p, nu, T and
I, z = (b - a)/sqrt(se_a^2 + se_b^2) with each run's own error from summary.json; honest errors
give z of unit variance: rms 1, about 5 % of them beyond 2.  The rms of z estimates the factor
by which the errors are too small (a chi-square of n pairs: its 95 % range is printed).

The two runs of a pair shear at the same rate but measure their own I (through their own mean
P_yy), so the columns "at b's I" move a to b's measured I first, along the slope of the
quantity against I (ln s/p, nu and ln T quadratic in ln I, fitted to all the runs given of the
same material; the error of that shift, from the two I errors, is added to the denominator).
"""

from __future__ import annotations

import math
import sys
from itertools import combinations

import numpy as np
from scipy import stats as sps

from benchmarks.common import finished_runs, run_with_page

QUANTITIES = (("stress_ratio", "s/p"), ("volume_fraction", "nu"), ("temperature", "T"), ("inertial_number", "I"))


def state_point(scene) -> tuple:
    """What makes two SS runs measure the same thing: all but the seed and the stop rule."""
    d = scene.dem
    return (scene.I, scene.e, scene.epsilon, scene.nu_s, scene.mu, d.n_spheres, d.stiffness, d.timestep)


def pairs(runs) -> list[tuple]:
    """(name, a, b) for every two SS runs of the same state point, b the one of the longer
    production."""
    groups: dict[tuple, list] = {}
    for rf in runs:
        groups.setdefault(state_point(rf.scene), []).append(rf)
    out = []
    for key, group in sorted(groups.items()):
        group.sort(key=lambda r: r.summary["strain_production"])
        name = group[0].scene.name or f"I = {key[0]:g}, mu = {key[4]:g}, {key[5]} spheres"
        out += [(name, a, b) for a, b in combinations(group, 2)]
    return out


def z_of(a: dict, b: dict) -> float:
    se = math.hypot(a["se"], b["se"])
    return (b["mean"] - a["mean"]) / se if se > 0 else math.nan


def slopes(runs) -> dict:
    """Per material (the state point less I), for each quantity, d(y)/d(ln I) as a function of
    ln I, y = ln q (nu: q itself), from a quadratic fitted to the runs given."""
    groups: dict[tuple, list] = {}
    for rf in runs:
        groups.setdefault(state_point(rf.scene)[1:], []).append(rf)
    out = {}
    for key, rs in groups.items():
        x = np.log([r.summary["inertial_number"]["mean"] for r in rs])
        for q, _ in QUANTITIES[:3]:
            y = np.array([r.summary[q]["mean"] for r in rs])
            y = y if q == "volume_fraction" else np.log(y)
            c = np.polyfit(x, y, 2) if len(set(np.round(x, 3))) >= 3 else np.zeros(3)
            out[key, q] = np.polyder(np.poly1d(c))
    return out


def z_at_b(q: str, a: dict, b: dict, Ia: dict, Ib: dict, slope) -> float:
    """z of q with a moved to b's measured I along ``slope``."""
    xa, xb = math.log(Ia["mean"]), math.log(Ib["mean"])
    k = float(slope(0.5 * (xa + xb)))
    log = q != "volume_fraction"
    ya, yb = (math.log(a["mean"]), math.log(b["mean"])) if log else (a["mean"], b["mean"])
    sa, sb = (a["se"] / a["mean"], b["se"] / b["mean"]) if log else (a["se"], b["se"])
    shift_se = abs(k) * math.hypot(Ia["se"] / Ia["mean"], Ib["se"] / Ib["mean"])
    se = math.sqrt(sa * sa + sb * sb + shift_se * shift_se)
    return (yb - ya - k * (xb - xa)) / se if se > 0 else math.nan


def honesty(zs: dict, zi: dict):
    """(quantity, how compared, the finite z of the pairs) for each quantity: as measured and,
    where a slope is known, at b's I."""
    for q, lab in QUANTITIES:
        for how, got in (("as measured", zs), ("at b's I", zi)):
            if q in got:
                z = np.array(got[q], float)
                yield lab, how, z[np.isfinite(z)]


def main() -> None:
    runs = finished_runs(__doc__, "SS")
    found = pairs(runs)
    if not found:
        print("error: no two runs of the same state point among the run folders given", file=sys.stderr)
        raise SystemExit(2)
    slope = slopes(runs)
    zs = {q: [] for q, _ in QUANTITIES}
    zi = {q: [] for q, _ in QUANTITIES[:3]}
    print("| scene | production a, b (strain) | "
          + " | ".join(f"{lab} a | {lab} b | z" + (f" | z at b's I" if q in zi else "") for q, lab in QUANTITIES)
          + " |")
    print("| --- | --- | " + " | ".join("---: | ---: | ---:" + (" | ---:" if q in zi else "") for q, _ in QUANTITIES)
          + " |")
    for name, ra, rb in found:
        sa, sb = ra.summary, rb.summary
        cells = []
        for q, _ in QUANTITIES:
            z = z_of(sa[q], sb[q])
            zs[q].append(z)
            cell = f"{sa[q]['mean']:.5g} ± {sa[q]['se']:.2g} | {sb[q]['mean']:.5g} ± {sb[q]['se']:.2g} | {z:+.2f}"
            if q in zi:
                z2 = z_at_b(q, sa[q], sb[q], sa["inertial_number"], sb["inertial_number"],
                            slope[state_point(rb.scene)[1:], q])
                zi[q].append(z2)
                cell += f" | {z2:+.2f}"
            cells.append(cell)
        print(f"| {name} | {sa['strain_production']:.1f}, {sb['strain_production']:.1f} | " + " | ".join(cells) + " |")
    n = len(found)
    lo, hi = (math.sqrt(sps.chi2.ppf(p, n) / n) for p in (0.025, 0.975))
    print(f"\n{n} pairs. z = (b - a)/sqrt(se_a^2 + se_b^2), each run's own error (dem.stats.estimate, as in "
          f"summary.json). Honest errors: rms z in [{lo:.2f}, {hi:.2f}] (95 % for {n} pairs), "
          "about 5 % beyond 2.\n")
    print("| quantity | compared | rms z | beyond 2 | largest abs z |")
    print("| --- | --- | ---: | ---: | ---: |")
    for lab, how, z in honesty(zs, zi):
        print(f"| {lab} | {how} | {np.sqrt(np.mean(z * z)):.2f} | {np.mean(np.abs(z) > 2):.0%} | {np.max(np.abs(z)):.2f} |")
    print("\nThe overlaps of each pair (regime in summary.json, in d): the largest of the production, and the "
          "99 % quantile over its rows of the largest at each row (dem.summary.overlap_regime, the regime's).\n")
    print("| scene | largest a | largest b | quantile a | quantile b |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name, ra, rb in found:
        a, b = ra.summary["regime"], rb.summary["regime"]
        print(f"| {name} | {a['max_overlap']:.4f} | {b['max_overlap']:.4f} | {a['overlap_p99']:.4f} | "
              f"{b['overlap_p99']:.4f} |")

if __name__ == "__main__":
    run_with_page("ss-repeat", "SS errors against independent runs of the same state point", main)
