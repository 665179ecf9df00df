"""Speed and accuracy of the theory solver; prints its numbers (no assertions).

    python benchmarks/bench_theory.py [--out out/bench] [--quick]

1. Work-precision: the full set of paper curves (EE; BE for the three (psi, mu) pairs; BB for
   H = 5, 10, 50; 30 values of U in [0.1, 3] each) with theory.sweep (batched: continuation
   through anchors, one stacked Newton iteration for the points between) and point by point
   (batch=False): total CPU time and the largest error of any point against a tight reference
   (tol 1e-13, point-by-point continuation), at several tolerances.
2. Single cold solves, the cost a command-line user sees.
3. Against two plain scipy.integrate.solve_bvp baselines, each warm-started along U (each
   point from the previous one's mesh and solution), on the paper set (210 points) and on the
   90-point set of EE, BE psi = pi/4 and BB H = 10: the transcription in the printed variables
   (theory.reference.solve_reference) and the strong formulation in ln(1 - nu/nu_s)
   (theory.reference.solve_log); each at the loosest of its tolerances that reaches 1e-8 in
   s/p and delta on every point.  The collocation sweep and each baseline are timed
   interleaved (sweep, baseline, sweep, ...), in CPU time of this process (time.process_time)
   and in wall time, because the machine may be loaded; the ratio uses the CPU times.
Single-threaded BLAS is forced so that "one core" holds.
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import parser  # noqa: E402
from benchmarks.timing import best_cpu_time  # noqa: E402
from theory import reference, solve, sweep  # noqa: E402
from theory.kit.files import make_folder  # noqa: E402
from theory.model import Model  # noqa: E402
from theory.paper import CURVES  # noqa: E402

U_SET = np.linspace(0.1, 3.0, 30)


def references():
    """Tight solutions at every point of the paper set (point-by-point continuation at tol 1e-13)."""
    refs = {}
    for label, (case, kw) in CURVES.items():
        refs[label] = sweep(case, U_SET, tol=1e-13, batch=False, **kw)
    return refs


def rel_err(sols, refs):
    es, ed = [], []
    for s, r in zip(sols, refs):
        if not r.converged:
            continue
        if not s.converged:
            return math.inf, math.inf
        es.append(abs(s.stress_ratio / r.stress_ratio - 1))
        ed.append(abs(s.thickness / r.thickness - 1))
    return max(es), max(ed)


def work_precision(refs, tols, batch=True):
    rows = []
    for tol in tols:
        t, out = best_cpu_time(lambda: {lab: sweep(case, U_SET, tol=tol, batch=batch, **kw)
                                        for lab, (case, kw) in CURVES.items()}, 5)
        err = [rel_err(out[lab], refs[lab]) for lab in CURVES]
        n = sum(len(v) for v in out.values())
        nodes = np.mean([s.nodes for v in out.values() for s in v if s.converged])
        rows.append({"tol": tol, "time_total_s": t, "time_per_point_ms": 1e3 * t / n, "mean_nodes": nodes,
                     "max_err_stress_ratio": max(e[0] for e in err), "max_err_thickness": max(e[1] for e in err)})
    return rows


def single_points(tols):
    """Cold single solves (no continuation), the cost a command-line user sees."""
    rows = []
    for case, U, kw in (("EE", 1.0, {}), ("BE", 1.0, {}), ("BB", 1.0, {}), ("BB", 9.5, {})):
        ref = solve(case, U, tol=1e-13, **kw)
        for tol in tols:
            t, s = best_cpu_time(lambda: solve(case, U, tol=tol, **kw), 3)
            rows.append({"case": case, "U": U, "tol": tol, "time_ms": 1e3 * t, "nodes": s.nodes,
                         "err_stress_ratio": abs(s.stress_ratio / ref.stress_ratio - 1),
                         "err_thickness": abs(s.thickness / ref.thickness - 1)})
    return rows


SET_90 = ("EE", "BE psi=pi/4 mu=0.5", "BB H=10")
BASELINES = {"printed": (reference.solve_reference, (1e-8, 1e-9)),
             "log": (reference.solve_log, (2e-8, 1e-8, 5e-9))}


def baseline(refs, tol, kind="printed", labels=None):
    """Plain solve_bvp along U, each point started from the previous one; returns (cpu s, wall s,
    worst errors (s/p, delta), points, failures)."""
    fn = BASELINES[kind][0]
    c0, t0 = time.process_time(), time.perf_counter()
    worst = [0.0, 0.0]
    npts = failed = 0
    for label in labels or CURVES:
        case, kw = CURVES[label]
        model = Model(epsilon=kw.get("epsilon", 0.53), nu_s=kw.get("nu_s", 0.587))
        guess = None
        for U, r in zip(U_SET, refs[label]):
            if not r.converged:
                continue
            if guess is None:  # the first point from a coarse version of the answer, as a user with bvp4c would
                guess = reference.guess_from(solve(case, U, tol=1e-4, **kw), n_mesh=21)
                if kind == "log":
                    guess = reference.to_log_guess(guess, model)
            s, d, res = fn(case, U, model, psi=kw.get("psi", math.pi / 4), H=kw.get("H"), guess=guess, tol=tol)
            npts += 1
            if res.status != 0:
                failed += 1
                guess = None
                continue
            worst[0] = max(worst[0], abs(s / r.stress_ratio - 1))
            worst[1] = max(worst[1], abs(d / r.thickness - 1))
            guess = (res.x, res.y, res.p)
    return time.process_time() - c0, time.perf_counter() - t0, worst, npts, failed


def sweep_cost(tol, labels, repeat=3):
    """Best CPU and wall time of theory.sweep over the curves ``labels``, and its worst errors."""
    best_c = best_w = math.inf
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = {lab: sweep(CURVES[lab][0], U_SET, tol=tol, **CURVES[lab][1]) for lab in labels}
        best_c, best_w = min(best_c, time.process_time() - c0), min(best_w, time.perf_counter() - t0)
    return best_c, best_w, out


def against_baselines(refs, tol, quick=False):
    """Section 3: each baseline at the loosest tolerance reaching 1e-8, interleaved with the sweep."""
    result = {}
    for set_name, labels in (("90-point set", list(SET_90)), ("paper set", list(CURVES))):
        n = len(labels) * len(U_SET)
        print(f"\n   {set_name} ({len(labels)} curves x {len(U_SET)} U = {n} points), collocation at tol {tol:.0e}")
        for kind, label in (("printed", "transcription in the printed variables"),
                            ("log", "strong: ln(1 - nu/nu_s) variable")):
            if quick and kind == "printed":
                continue
            for btol in BASELINES[kind][1]:
                c_ours, w_ours, _ = sweep_cost(tol, labels)
                c, w, worst, npts, failed = baseline(refs, btol, kind, labels)
                c_ours2, w_ours2, _ = sweep_cost(tol, labels)
                c_ours, w_ours = min(c_ours, c_ours2), min(w_ours, w_ours2)
                reached = worst[0] < 1e-8 and worst[1] < 1e-8
                print(f"   solve_bvp {label}, tol {btol:.0e}: CPU {c:.2f} s (wall {w:.2f} s) for {npts} points, "
                      f"{failed} did not converge; max err of the others s/p {worst[0]:.1e}, delta {worst[1]:.1e}"
                      f"{'' if reached else ' (not below 1e-8: tighter)'}")
                if reached:
                    ratio, ratio_wall = c / c_ours, w / w_ours
                    print(f"     collocation sweep, interleaved: CPU {1e3 * c_ours:.1f} ms (wall {1e3 * w_ours:.1f} ms); "
                          f"at equal accuracy (< 1e-8) the collocation is {ratio:.0f} times faster in CPU time "
                          f"({ratio_wall:.0f} in wall time; target: at least 100)"
                          + (f", and solve_bvp failed on {failed} points" if failed else ""))
                    result[f"{set_name}, {kind}"] = {"tol": btol, "cpu_s": c, "wall_s": w, "points": npts,
                                                     "err": worst, "ours_cpu_s": c_ours, "ours_wall_s": w_ours,
                                                     "ratio_cpu": ratio, "ratio_wall": ratio_wall}
                    break
    return result


def cli_cold_start():
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "comparison.cli.main", "solve", "--case", "BB", "--U", "1", "--json"],
                   check=True, capture_output=True)
    return time.perf_counter() - t


def plot(rows_wp, rows_sp, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    rows = sorted(rows_wp, key=lambda r: r["time_per_point_ms"])  # in order of cost
    t = [r["time_per_point_ms"] for r in rows]
    a.loglog(t, [max(r["max_err_stress_ratio"], 1e-17) for r in rows], "o-", label="s/p")
    a.loglog(t, [max(r["max_err_thickness"], 1e-17) for r in rows], "s-", label="delta")
    for r, x in zip(rows, t):
        a.annotate(f"tol {r['tol']:.0e}", (x, max(r["max_err_thickness"], 1e-17)), fontsize=7,
                   xytext=(4, 4), textcoords="offset points")
    a.set_xlabel("CPU time per point along a sweep (ms)")
    a.set_ylabel("largest relative error over the paper set")
    a.set_title("theory.sweep (paper set, 210 points)")
    a.legend(loc="upper right")
    for case, U in (("EE", 1.0), ("BE", 1.0), ("BB", 1.0), ("BB", 9.5)):
        sel = sorted((r for r in rows_sp if r["case"] == case and r["U"] == U), key=lambda r: r["time_ms"])
        b.loglog([r["time_ms"] for r in sel], [max(r["err_thickness"], 1e-17) for r in sel], "o-",
                 label=f"{case}, U = {U:g}")
    b.set_xlabel("CPU time per cold solve (ms)")
    b.set_ylabel("relative error in delta")
    b.set_title("single cold solves")
    b.legend(loc="upper right")
    for ax in (a, b):  # plain numbers on the time axis, no crowded minor labels
        ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="major", alpha=0.3)
    fig.savefig(path, dpi=120)


def main():
    ap = parser(__doc__, "out/bench")
    ap.add_argument("--quick", action="store_true", help="only the strong solve_bvp baseline")
    args = ap.parse_args()
    out = make_folder(args.out)

    print("reference solutions (tol 1e-13) ...", flush=True)
    refs = references()
    tols = [1e-4, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12]
    print(f"load average before timing: {os.getloadavg()[0]:.2f} (2 cores)")
    tables = {}
    for batch, title in ((True, "theory.sweep, batched (the default)"), (False, "point-by-point continuation")):
        wp = tables[batch] = work_precision(refs, tols, batch=batch)
        print(f"\n1{'a' if batch else 'b'}. paper set (7 curves x 30 U), {title}, one core, CPU time, best of 5")
        print(f"{'tol':>8} {'CPU s':>9} {'ms/point':>9} {'nodes':>6} {'max err s/p':>12} {'max err delta':>14}")
        for r in wp:
            print(f"{r['tol']:8.0e} {r['time_total_s']:9.4f} {r['time_per_point_ms']:9.3f} {r['mean_nodes']:6.1f} "
                  f"{r['max_err_stress_ratio']:12.2e} {r['max_err_thickness']:14.2e}")
        ok = [r for r in wp if r["max_err_stress_ratio"] < 1e-8 and r["max_err_thickness"] < 1e-8]
        cheapest = min(ok, key=lambda r: r["time_total_s"]) if ok else None
        if cheapest:
            print(f"   cheapest tolerance with every point below 1e-8: tol {cheapest['tol']:.0e}, "
                  f"{cheapest['time_total_s'] * 1e3:.1f} ms for the whole set (target: under 100 ms)")
    wp = tables[True]
    ok = [r for r in wp if r["max_err_stress_ratio"] < 1e-8 and r["max_err_thickness"] < 1e-8]
    best = min(ok, key=lambda r: r["time_total_s"]) if ok else None

    sp = single_points([1e-6, 1e-8, 1e-10, 1e-12])
    print("\n2. single cold solves (CPU time, best of 3)")
    print(f"{'case':>4} {'U':>5} {'tol':>8} {'CPU ms':>8} {'nodes':>6} {'err s/p':>10} {'err delta':>10}")
    for r in sp:
        print(f"{r['case']:>4} {r['U']:5g} {r['tol']:8.0e} {r['time_ms']:8.2f} {r['nodes']:6d} "
              f"{r['err_stress_ratio']:10.1e} {r['err_thickness']:10.1e}")
    print(f"\n   command line, cold (python start, imports, one BB solve): {cli_cold_start():.2f} s; "
          f"nothing is compiled, so there is no first-call cost beyond imports")

    result = {"work_precision": wp, "work_precision_point_by_point": tables[False], "single": sp}
    if best:
        print(f"\n3. plain solve_bvp, warm-started along U, against theory.sweep at tol {best['tol']:.0e}; "
              f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        result["baselines"] = against_baselines(refs, best["tol"], quick=args.quick)
    plot(wp, sp, out / "theory_work_precision.png")
    (out / "bench_theory.json").write_text(json.dumps(result, indent=1, default=float))
    print(f"\nwrote {out}/theory_work_precision.png and bench_theory.json")


if __name__ == "__main__":
    main()
