"""Speed and accuracy of the theory solver; prints its numbers (no assertions).

    python benchmarks/bench_theory.py [--out out/bench] [--quick]

1. Work-precision: the full set of paper curves (EE; BE for the three (psi, mu) pairs; BB for
   H = 5, 10, 50; 30 values of U in [0.1, 3] each) with theory.sweep (batched: one point alone,
   then each side of it by the compiled path one point after another in one compiled call, or by
   the numpy path in waves, one stacked Newton iteration per wave) and point by point
   (batch=False): total CPU time and the largest error of any point against a tight reference
   (tol 1e-13, point-by-point continuation), at several tolerances.
2. Single cold solves, the cost a command-line user sees.
3. Against the strongest plain scipy.integrate.solve_bvp this script can write (solve_bvp_log
   below): the volume fraction carried as l = ln(1 - nu/nu_s), exact Jacobians of the ODEs and
   of the boundary conditions (fun_jac, bc_jac), warm-started along U (each point from the
   previous solution, sampled on a fresh uniform mesh so that the mesh does not grow from point
   to point), at the loosest of its tolerances that reaches 1e-8 in s/p and delta on every
   point; on the 90-point set of EE, BE psi = pi/4 and BB H = 10 and on the paper set (210
   points); theory.sweep likewise at the loosest of the tolerances of section 1a that reaches
   1e-8 on every point of the paper set.  The collocation sweep and the baseline are timed
   interleaved (sweep, baseline, sweep), in CPU time of this process (time.process_time) and in
   wall time, because the machine may be loaded; the ratio uses the CPU times.  Both are
   checked against the reference; the results page is docs/results/bench-theory.md.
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

import numpy as np  # noqa: E402
import scipy.integrate  # noqa: E402

from benchmarks.common import parser, write_results_page  # noqa: E402
from benchmarks.timing import best_cpu_time  # noqa: E402
from theory import compiled, reference, solve, sweep  # noqa: E402
from theory.kit.files import make_folder  # noqa: E402
from theory.model import Model  # noqa: E402
from theory.paper import CURVES  # noqa: E402

U_SET = np.linspace(0.1, 3.0, 30)
BASELINE_MESH = 41  # each warm start samples the previous solution on this many uniform nodes
BASELINE_TOLS = (1e-6, 5e-7, 2e-7, 1e-7, 5e-8)


def solve_bvp_log(case, U, m, psi=None, H=None, guess=None, tol=1e-6, max_nodes=100000):
    """scipy.integrate.solve_bvp on xi = y/delta in [0, 1] with y = [l, u, Q(, hold-up for BB)],
    l = ln(1 - nu/nu_s), and the parameters p = [s, delta]; the ODEs of the theory
    (l' = -delta Q A/(nu_s - nu), u' = delta s B, Q' = delta (s^2 B - C/s), with A, B, C of
    Model.interior) and the boundary conditions (Eqs. 10-12) with their exact Jacobians.
    ``guess`` = (xi, y, p); returns (s, delta, result)."""
    bb = case == "BB"
    nus = m.nu_s
    n = 4 if bb else 3
    c6 = 6.0 / math.pi

    def nu_x(l):
        """nu and x = nu_s - nu of l = ln(1 - nu/nu_s) (an array or a number)."""
        x = nus * np.exp(l)
        return nus - x, x

    def fun(xi, y, p):
        s, d = p
        nu, x = nu_x(y[0])
        A, B, C = m.interior_values(nu, x)
        out = np.empty((n, xi.size))
        out[0] = -d * y[2] * A / x
        out[1] = d * s * B
        out[2] = d * (s * s * B - C / s)
        if bb:
            out[3] = d * c6 * nu
        return out

    def fun_jac(xi, y, p):
        s, d = p
        nu, x = nu_x(y[0])
        A, A1, B, B1, C, C1 = m.interior(nu, x)
        Q = y[2]
        k = xi.size
        J = np.zeros((n, n, k))
        Jp = np.zeros((n, 2, k))
        Ax = A / x
        J[0, 0] = d * Q * (A1 + Ax)
        J[0, 2] = -d * Ax
        Jp[0, 1] = -Q * Ax
        J[1, 0] = -d * s * B1 * x
        Jp[1, 0] = d * B
        Jp[1, 1] = s * B
        J[2, 0] = -d * (s * s * B1 - C1 / s) * x
        Jp[2, 0] = d * (2 * s * B + C / (s * s))
        Jp[2, 1] = s * s * B - C / s
        if bb:
            J[3, 0] = -d * c6 * x
            Jp[3, 1] = c6 * nu
        return J, Jp

    l_bed = math.log1p(-m.nu_bed / nus)

    def bc_all(ya, yb, p):
        s, d = p
        na, xa = nu_x(ya[0])
        nb, xb = nu_x(yb[0])
        r = np.zeros(n + 2)
        Ja, Jb, Jp = np.zeros((n + 2, n)), np.zeros((n + 2, n)), np.zeros((n + 2, 2))
        # the walls' values, each (value, d/d nu, d/d s): the flux q and the slip u
        if case == "BB":
            qa, ua = m.bumpy_flux(na, s, psi)
        else:
            qa, ua = m.erodible_flux(na, s), (0.0, 0.0, 0.0)
        if case == "EE":
            qb, ub = m.erodible_flux(nb, s), (0.0, 0.0, 0.0)
        else:
            qb, ub = m.bumpy_flux(nb, s, psi)
        # r_i = y_j - c + sign v at one wall, v one of its values (d nu/d l = -x)
        bottom, top = (ya, xa, Ja), (yb, xb, Jb)
        for i, (y, x, J), j, (v, v_n, v_s), sign, c in (
                (0, bottom, 1, ua, -1.0, 0.0),     # u(0) - slip_bottom
                (1, top, 1, ub, 1.0, U),           # u(1) - (U - slip_top)
                (2, bottom, 2, qa, -1.0, 0.0),     # Q(0) - q_bottom
                (3, top, 2, qb, 1.0, 0.0)):        # Q(1) + q_top
            r[i] = y[j] - c + sign * v
            J[i, j] = 1.0
            J[i, 0] = -sign * v_n * x
            Jp[i, 0] = sign * v_s
        if bb:
            r[4] = ya[3]
            Ja[4, 3] = 1.0
            r[5] = yb[3] - H
            Jb[5, 3] = 1.0
        else:
            r[4] = ya[0] - l_bed
            Ja[4, 0] = 1.0
        return r, (Ja, Jb, Jp)

    def bc(ya, yb, p):
        return bc_all(ya, yb, p)[0]

    def bc_jac(ya, yb, p):
        return bc_all(ya, yb, p)[1]

    xi, y0, p0 = guess
    with np.errstate(all="ignore"):
        res = scipy.integrate.solve_bvp(fun, bc, xi, y0, p=np.asarray(p0, float), tol=tol, max_nodes=max_nodes,
                                        bc_tol=tol, fun_jac=fun_jac, bc_jac=bc_jac)
    return res.p[0], res.p[1], res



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


def baseline(refs, tol, labels):
    """solve_bvp_log along U, each point started from the previous solution (sampled on
    BASELINE_MESH uniform nodes), the first of each curve from a coarse collocation solve
    (tol 1e-4, not timed); returns (cpu s, wall s, worst errors (s/p, delta), points, failures)."""
    cpu = wall = 0.0
    worst = [0.0, 0.0]
    npts = failed = 0
    mesh = np.linspace(0.0, 1.0, BASELINE_MESH)
    for label in labels:
        case, kw = CURVES[label]
        model = Model(epsilon=kw.get("epsilon", 0.53), nu_s=kw.get("nu_s", 0.587))
        guess = None
        for U, r in zip(U_SET, refs[label]):
            if not r.converged:
                continue
            if guess is None:  # a coarse version of the answer, as a user of bvp4c would start
                guess = reference.to_log_guess(reference.guess_from(solve(case, U, tol=1e-4, **kw), n_mesh=21), model)
            c0, t0 = time.process_time(), time.perf_counter()
            s, d, res = solve_bvp_log(case, U, model, psi=kw.get("psi", math.pi / 4), H=kw.get("H"), guess=guess,
                                      tol=tol)
            if res.status == 0:
                guess = (mesh, res.sol(mesh), res.p)
            cpu += time.process_time() - c0
            wall += time.perf_counter() - t0
            npts += 1
            if res.status != 0:
                failed += 1
                guess = None
                continue
            worst[0] = max(worst[0], abs(s / r.stress_ratio - 1))
            worst[1] = max(worst[1], abs(d / r.thickness - 1))
    return cpu, wall, worst, npts, failed


def sweep_cost(tol, labels, repeat=3):
    """Best CPU and wall time of theory.sweep over the curves ``labels``, and its solutions."""
    best_c = best_w = math.inf
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = {lab: sweep(CURVES[lab][0], U_SET, tol=tol, **CURVES[lab][1]) for lab in labels}
        best_c, best_w = min(best_c, time.process_time() - c0), min(best_w, time.perf_counter() - t0)
    return best_c, best_w, out


def against_baseline(refs, tol, say):
    """Section 3: the baseline at the loosest tolerance reaching 1e-8, interleaved with the sweep."""
    result = {}
    for set_name, labels in (("90-point set", list(SET_90)), ("paper set", list(CURVES))):
        n = sum(r.converged for lab in labels for r in refs[lab])
        say(f"\n   {set_name} ({len(labels)} curves x {len(U_SET)} U, {n} points with a solution), "
            f"theory.sweep at tol {tol:.0e}")
        for btol in BASELINE_TOLS:
            c_ours, w_ours, out = sweep_cost(tol, labels)
            c, w, worst, npts, failed = baseline(refs, btol, labels)
            c_ours2, w_ours2, _ = sweep_cost(tol, labels)
            c_ours, w_ours = min(c_ours, c_ours2), min(w_ours, w_ours2)
            errs = [rel_err(out[lab], refs[lab]) for lab in labels]
            ours = [max(e[0] for e in errs), max(e[1] for e in errs)]
            reached = worst[0] < 1e-8 and worst[1] < 1e-8 and not failed
            say(f"   solve_bvp_log, tol {btol:.0e}: CPU {c:.3f} s (wall {w:.3f} s) for {npts} points, "
                f"{failed} did not converge; max err s/p {worst[0]:.1e}, delta {worst[1]:.1e}"
                f"{'' if reached else ' (not below 1e-8: tighter)'}")
            if reached:
                ratio, ratio_wall = c / c_ours, w / w_ours
                say(f"   theory.sweep, interleaved: CPU {1e3 * c_ours:.1f} ms (wall {1e3 * w_ours:.1f} ms); "
                    f"max err s/p {ours[0]:.1e}, delta {ours[1]:.1e}"
                    f"{'' if max(ours) < 1e-8 else ' (NOT below 1e-8)'}")
                say(f"   at equal accuracy (< 1e-8) theory.sweep is {ratio:.0f} times faster in CPU time "
                    f"({ratio_wall:.0f} in wall time; target: at least 100)")
                result[set_name] = {"tol": btol, "cpu_s": c, "wall_s": w, "points": npts, "err": worst,
                                    "ours_tol": tol, "ours_cpu_s": c_ours, "ours_wall_s": w_ours, "ours_err": ours,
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
    ap.add_argument("--quick", action="store_true",
                    help="section 1a at three tolerances and section 3 only (no point-by-point table, no cold solves)")
    args = ap.parse_args()
    out = make_folder(args.out)
    lines = []

    def say(text=""):
        print(text, flush=True)
        lines.append(text)

    print("reference solutions (tol 1e-13) ...", flush=True)
    refs = references()
    tols = [2e-7, 1e-7, 1e-8, 1e-9] if args.quick else [1e-4, 1e-6, 5e-7, 2e-7, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12]
    say(f"load average before timing: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    say("compiled path (theory/compiled.py, numba): " + ("on" if compiled.available() else
        "off (numba not installed, or SHEARBAND_COMPILED=0): the numpy path"))
    tables = {}
    for batch, title in ((True, "theory.sweep, batched (the default)"), (False, "point-by-point continuation")):
        if args.quick and not batch:
            continue
        wp = tables[batch] = work_precision(refs, tols, batch=batch)
        say(f"\n1{'a' if batch else 'b'}. paper set (7 curves x 30 U), {title}, one core, CPU time, best of 5")
        say(f"{'tol':>8} {'CPU s':>9} {'ms/point':>9} {'nodes':>6} {'max err s/p':>12} {'max err delta':>14}")
        for r in wp:
            say(f"{r['tol']:8.0e} {r['time_total_s']:9.4f} {r['time_per_point_ms']:9.3f} {r['mean_nodes']:6.1f} "
                f"{r['max_err_stress_ratio']:12.2e} {r['max_err_thickness']:14.2e}")
        ok = [r for r in wp if r["max_err_stress_ratio"] < 1e-8 and r["max_err_thickness"] < 1e-8]
        loosest = max(ok, key=lambda r: r["tol"]) if ok else None
        if loosest:
            say(f"   loosest tolerance with every point below 1e-8: tol {loosest['tol']:.0e}, "
                f"{loosest['time_total_s'] * 1e3:.1f} ms for the whole set")
    wp = tables[True]
    ok = [r for r in wp if r["max_err_stress_ratio"] < 1e-8 and r["max_err_thickness"] < 1e-8]
    best = max(ok, key=lambda r: r["tol"]) if ok else None  # as for the baseline: the loosest that reaches 1e-8
    result = {"work_precision": wp, "work_precision_point_by_point": tables.get(False)}

    sp = []
    if not args.quick:
        sp = single_points([1e-6, 1e-8, 1e-10, 1e-12])
        say("\n2. single cold solves (CPU time, best of 3)")
        say(f"{'case':>4} {'U':>5} {'tol':>8} {'CPU ms':>8} {'nodes':>6} {'err s/p':>10} {'err delta':>10}")
        for r in sp:
            say(f"{r['case']:>4} {r['U']:5g} {r['tol']:8.0e} {r['time_ms']:8.2f} {r['nodes']:6d} "
                f"{r['err_stress_ratio']:10.1e} {r['err_thickness']:10.1e}")
        cold = cli_cold_start()
        say(f"\n   command line, cold (python start, imports, one BB solve): {cold:.2f} s"
            + ("; with the compiled kernels loaded from numba's cache (compiled once per machine)"
               if compiled.available() else "; nothing is compiled, so there is no first-call cost beyond imports"))
        result["single"] = sp

    if best:
        say(f"\n3. the strong plain solve_bvp (ln(1 - nu/nu_s), exact Jacobians, warm-started along U) against "
            f"theory.sweep at tol {best['tol']:.0e}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        result["baseline"] = against_baseline(refs, best["tol"], say)
    if sp:
        plot(wp, sp, out / "theory_work_precision.png")
    (out / "bench_theory.json").write_text(json.dumps(result, indent=1, default=float))
    command = "python benchmarks/bench_theory.py" + (" --quick" if args.quick else "")
    page = write_results_page("bench-theory", "Theory solver: speed and accuracy", "```\n" + "\n".join(lines)
                              + "\n```\n", command)
    print(f"\nwrote {out}/bench_theory.json, {page}" + (f" and {out}/theory_work_precision.png" if sp else ""))


if __name__ == "__main__":
    main()
