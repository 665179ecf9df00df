"""Error against run time, for the theory and the DEM; prints its numbers, writes plots, and
states the recommended defaults that follow from them.

    python benchmarks/error_vs_runtime.py [--out out/error_vs_runtime] [--no-dem] [--no-theory]
                                          [--quick]

Theory (work-precision).  For EE, BE and BB (H = 10) at U = 1 and BB at U = 30 (where nu
crosses the g0 blend at 0.4 and the gap is split into Chebyshev pieces): the error of s/p, of
delta and of the profile nu(y/delta) (largest difference on 201 points) against a reference
solved at tol = 1e-13, and the CPU time per solve (best of 5), across tolerances (the mesh refined
until the Chebyshev coefficients decay), across fixed mesh sizes N (no refinement), and for
the strong plain solve_bvp formulation (theory.reference.solve_log) across its tolerances.
For the blend case, a table of the convergence on each piece at fixed N per piece against
one interval over the whole gap, with the fitted orders.

DEM.  BB, H = 10, U = 1, paper material, np = 1 per run and two runs at once:

* simulated time: one run of production time T_LONG; its first T of production (T from 10
  to T_LONG) gives s/p and the gap with their standard errors (dem.stats.estimate, as in
  summary.json), and the profiles nu and u/U (frames up to T), each with its distance to the
  whole run; wall time of the first T is the run's wall time scaled by its share of the steps;
* system size: wall areas 9 to 64 d^2 (90 to 640 flowing spheres), production T_SIZE each:
  s/p and the gap, their errors, the distance to the largest system, and the wall time;
* stiffness: k = 1e3, 1e4, 1e5 p d at 36 d^2 (16 d^2 crystallises): s/p and the gap, the
  largest overlap, and the distance to the stiffest (the rigid limit the theory assumes).

Distances are judged against the combined standard error: "within 2 s.e." means
|x - x_ref| <= 2 (se^2 + se_ref^2)^(1/2).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import re
import time
from pathlib import Path

import numpy as np

from benchmarks.common import parser, run_with_page
from benchmarks.timing import best_cpu_time
from theory.kit.files import atomic_write, make_folder
from theory.kit.numfmt import format_pm

TOLS = (1e-3, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
MESHES = (4, 6, 8, 12, 16, 24, 32)
POINTS = (("EE", 1.0, {}), ("BE", 1.0, {}), ("BB", 1.0, {"H": 10.0}), ("BB", 30.0, {"H": 10.0}))
BVP_TOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
PIECE_MESHES = (6, 8, 10, 12, 16, 20, 24)
BASE = {"case": "BB", "U": 1.0, "H": 10.0, "psi": "pi/4", "e": 0.7, "mu": 0.5}
T_LONG, T_SIZE = 300.0, 100.0
#: Wall area of the long run (16 d^2 drifts for hundreds of time units: docs/results/error-vs-runtime.md).
A_LONG = 36.0
AREAS = (9.0, 16.0, 36.0, 64.0)
STIFFNESS = (1.0e3, 1.0e4, 1.0e5)
#: Wall area of the stiffness series (16 d^2 crystallises, solid-like fraction up to 0.61).
A_STIFF = 36.0
QUICK = {"A_LONG": 16.0, "T_LONG": 60.0, "T_SIZE": 20.0, "AREAS": (9.0, 16.0), "STIFFNESS": (1.0e3, 1.0e4),
         "A_STIFF": 16.0}


# ---------------------------------------------------------------------- theory


def _nu_on(sol, xi):
    return sol.interpolate(sol.nu, np.asarray(xi) * sol.thickness)


def _log_baseline(case, U, kw, ref, tol):
    """The strong solve_bvp formulation (ln(1 - nu/nu_s)) started from a coarse answer, as in
    bench_theory.py; returns (Solution-like dict, seconds) or None where it fails."""
    from theory import reference, solve
    from theory.model import Model

    model = Model()
    guess = reference.to_log_guess(reference.guess_from(solve(case, U, tol=1e-4, **kw), n_mesh=21), model)
    t0 = time.process_time()
    s, d, res = reference.solve_log(case, U, model, psi=math.pi / 4, H=kw.get("H"), guess=guess, tol=tol)
    t = time.process_time() - t0
    if res.status != 0:
        return None
    nu = model.nu_s * -np.expm1(res.sol(np.linspace(0.0, 1.0, 201))[0])
    return {"stress_ratio": s, "thickness": d, "nu": nu, "nodes": len(res.x)}, t


def theory_part(out: Path) -> dict:
    from theory import solve, solver

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    xi = np.linspace(0.0, 1.0, 201)
    res = {}
    print("\n== theory: work-precision (error against a reference at tol 1e-13) ==")
    print(f"{'case':9} {'series':8} {'value':>8} {'status':11} {'nodes':>5} {'ms':>8} {'err s/p':>9} {'err delta':>9} "
          f"{'err nu(y)':>9}")
    for case, U, kw in POINTS:
        name = f"{case} U={U:g}"
        ref = solve(case, U, tol=1e-13, **kw)
        nu_ref = _nu_on(ref, xi)
        rows = []
        for series, values in (("tol", TOLS), ("mesh", MESHES), ("solve_bvp", BVP_TOLS)):
            if series == "mesh" and ref.pieces > 1:
                continue  # on pieces: the fixed-N table of piece_orders below
            for v in values:
                if series == "solve_bvp":
                    got = _log_baseline(case, U, kw, ref, v)
                    if got is None:
                        rows.append({"series": series, "value": v, "status": "failed"})
                        continue
                    sol, t = got
                    e_sp = abs(sol["stress_ratio"] / ref.stress_ratio - 1)
                    e_d = abs(sol["thickness"] / ref.thickness - 1)
                    e_nu = float(np.max(np.abs(sol["nu"] - nu_ref)))
                    status, nodes = "converged", sol["nodes"]
                else:
                    if series == "tol":
                        fn = (lambda v=v: solve(case, U, tol=v, **kw))
                    else:  # Newton on N + 1 nodes from the cold start, no refinement and no fallback
                        fn = (lambda v=v: solver.solve_problem(ref._problem, tol=1e-13, nodes=v, max_nodes=v))
                    t, sol = best_cpu_time(fn, 5)
                    if not np.isfinite(sol.stress_ratio) or not sol.nu.size:
                        rows.append({"series": series, "value": v, "status": sol.status, "seconds": t})
                        continue
                    e_sp = abs(sol.stress_ratio / ref.stress_ratio - 1)
                    e_d = abs(sol.thickness / ref.thickness - 1)
                    e_nu = float(np.max(np.abs(_nu_on(sol, xi) - nu_ref)))
                    status, nodes = sol.status, sol.nodes
                rows.append({"series": series, "value": v, "status": status, "nodes": nodes, "seconds": t,
                             "err_stress_ratio": e_sp, "err_thickness": e_d, "err_nu": e_nu})
                shown = f"{v:8.0e}" if series != "mesh" else f"{v:8d}"
                print(f"{name:9} {series:8} {shown} {status:11} {nodes:5d} {1e3 * t:8.2f} {e_sp:9.1e} "
                      f"{e_d:9.1e} {e_nu:9.1e}")
        res[name] = {"reference": {"stress_ratio": ref.stress_ratio, "thickness": ref.thickness, "nodes": ref.nodes,
                                   "pieces": ref.pieces}, "rows": rows}
    print("(series: tol = adaptive collocation at that tolerance; mesh = Newton on N + 1 nodes from the cold start, "
          "one interval, no refinement (status 'resolution' where N is below what tol 1e-13 needs); solve_bvp = "
          "theory.reference.solve_log at that tol, from a coarse answer.  Times are CPU times of this process, best of "
          "5 (one for solve_bvp))")
    res["pieces"] = piece_orders()
    _plot_theory(res, out / "theory_work_precision.png")
    # recommendation: the loosest tolerance whose errors are all below 1e-8 in every case
    ok_tols = []
    for tol in TOLS:
        errs = [max(r["err_stress_ratio"], r["err_thickness"], r["err_nu"]) for c in _cases(res).values()
                for r in c["rows"] if r["series"] == "tol" and r["value"] == tol and "err_nu" in r]
        if len(errs) == len(POINTS) and max(errs) < 1e-8:
            ok_tols.append(tol)
    res["recommended_tol"] = max(ok_tols) if ok_tols else None
    t_def = [r["seconds"] for c in _cases(res).values() for r in c["rows"]
             if r["series"] == "tol" and r["value"] == 1e-10]
    res["default_tol_ms"] = [1e3 * t for t in t_def]
    return res


def _cases(res) -> dict:
    """The work-precision entries of the theory results (one per case and U)."""
    return {k: v for k, v in res.items() if isinstance(v, dict) and "rows" in v}


def piece_orders(case="BB", U=30.0, H=10.0) -> dict:
    """Convergence on each piece at the g0 blend: the piecewise system on N intervals per piece,
    and one interval over the whole gap on N intervals, each solved by Newton at that fixed N;
    the error of s/p and delta against the adaptive solve at tol 1e-13 and each piece's
    coefficient tail; then the fitted orders (geometric rate per piece, algebraic for one
    interval)."""
    from theory import collocation, newton, pieces, solve

    ref = solve(case, U, H=H, tol=1e-13)
    p = ref._problem
    kink = 0.4
    w_kink = math.log(p.model.nu_s - kink)
    K = ref.pieces
    n = ref.nodes // K - 1
    z_ref = np.concatenate([np.concatenate([np.log(p.model.nu_s - v[0]), v[1]]) for v in
                            zip(ref.nu.reshape(K, -1), ref.Q.reshape(K, -1))]
                           + [np.array(ref.breaks) / ref.thickness, [ref.stress_ratio, ref.thickness]])
    print(f"\n== theory: convergence on each piece, {case} U = {U:g} H = {H:g} (nu crosses 0.4 at y = "
          + ", ".join(f"{b:.3f}" for b in ref.breaks) + f" d; {K} pieces) ==")
    print(f"{'N/piece':>7} {'err s/p':>9} {'err delta':>9}  " + "  ".join(f"{'tail ' + str(k + 1):>8}" for k in range(K))
          + f"   |  {'N (one)':>7} {'err s/p':>9} {'tail':>8}")
    rows = []
    for N in PIECE_MESHES:
        z = pieces.resample(z_ref, n, K, N)
        z, status, _ = pieces.newton(p, z, N, K, w_kink, 1e-14)
        tails = pieces.tails(p, z, N, K)
        e_sp, e_d = abs(z[-2] / ref.stress_ratio - 1), abs(z[-1] / ref.thickness - 1)
        N1 = K * N + K - 1  # one interval with as many nodes as all the pieces
        z1 = collocation.resample(ref._z, ref._N, N1)
        z1, st1, _, _ = newton.newton(p, z1, N1, 1e-14)
        e1 = abs(z1[-2] / ref.stress_ratio - 1)
        t1 = collocation._resolution(p, z1, N1)
        rows.append({"N": N, "status": status, "err_stress_ratio": e_sp, "err_thickness": e_d,
                     "tails": [float(t) for t in tails], "N_single": N1, "single_status": st1,
                     "single_err_stress_ratio": e1, "single_tail": t1})
        print(f"{N:7d} {e_sp:9.1e} {e_d:9.1e}  " + "  ".join(f"{t:8.1e}" for t in tails)
              + f"   |  {N1:7d} {e1:9.1e} {t1:8.1e}")
    Ns = np.array([r["N"] for r in rows], dtype=float)
    orders = {}
    for k in range(K):
        tk = np.array([r["tails"][k] for r in rows])
        sel = tk > 1e-15
        if sel.sum() >= 2:  # |c_N| ~ exp(-a N): a per node
            orders[f"piece {k + 1}"] = float(-np.polyfit(Ns[sel], np.log(tk[sel]), 1)[0])
    N1s = np.array([r["N_single"] for r in rows], dtype=float)
    t1s = np.array([r["single_tail"] for r in rows])
    algebraic = float(-np.polyfit(np.log(N1s), np.log(t1s), 1)[0])
    print("   geometric rate of each piece's tail (|c_N| ~ exp(-a N)): "
          + ", ".join(f"{k}: a = {a:.2f}" for k, a in orders.items())
          + f"; one interval: |c_N| ~ N^-{algebraic:.1f} (algebraic)")
    return {"table": rows, "geometric_rates": orders, "single_algebraic_order": algebraic}


def _plot_theory(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import LogLocator, NullFormatter

    names = list(_cases(res))
    methods = {"tol": ("o-", "collocation, adaptive (by tol)"), "mesh": ("s--", "collocation, fixed N"),
               "solve_bvp": ("^:", "solve_bvp, ln(1 - nu/nu_s) (by tol)")}
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), constrained_layout=True)
    for ax, key, title in zip(axes, ("err_stress_ratio", "err_thickness", "err_nu"),
                              ("relative error of s/p", r"relative error of $\delta$",
                               r"largest error of $\nu(y/\delta)$")):
        for k, name in enumerate(names):
            for series, (mk, _) in methods.items():
                rows = sorted((r for r in res[name]["rows"] if r["series"] == series and key in r),
                              key=lambda r: r["seconds"])  # each curve in order of cost
                if rows:
                    ax.loglog([1e3 * r["seconds"] for r in rows], [max(r[key], 1e-16) for r in rows], mk,
                              color=f"C{k}", ms=4)
        ax.set_xlabel("CPU time per solve (ms)")
        ax.set_title(title)
        ax.xaxis.set_major_locator(LogLocator(base=10, numticks=8))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_major_locator(LogLocator(base=10, numticks=9))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.axhline(1e-8, color="0.6", lw=0.8)
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel("error against the reference (tol 1e-13)")
    handles = [Line2D([], [], color=f"C{k}", lw=2, label=name) for k, name in enumerate(names)]
    handles += [Line2D([], [], color="k", ls=mk[1:] or "-", marker=mk[0], label=lab) for mk, lab in methods.values()]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    _save(fig, path)


def _save(fig, path):
    from theory.kit.files import save_figure

    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)


# ---------------------------------------------------------------------- DEM
def _scene(name, **dem):
    from theory.kit.scene import Scene

    d = {"wall_area": 16.0, "target_se": 1e-4, "max_time": T_SIZE, **dem}
    return Scene.from_mapping({**BASE, "name": name, "dem": d})


def _run(scene, runs: Path):
    from dem import run

    t = time.perf_counter()
    s = run(scene, runs, np=1, progress=False)
    print(f"  {scene.name}: {s['n_flow']} spheres, t_production {s['t_production']:.0f}, s/p "
          f"{format_pm(s['stress_ratio']['mean'], s['stress_ratio']['se'])}, wall {s['wall_time_s']:.0f} s "
          f"({time.perf_counter() - t:.0f} s here)", flush=True)
    return s


def within(a, sa, b, sb, k=2.0):
    return abs(a - b) <= k * math.hypot(sa, sb)


def _against(s: dict, ref: dict):
    """(s/p, its s.e., distance to the reference run's s/p, within 2 combined s.e.?) of a summary."""
    sp, se = s["stress_ratio"]["mean"], s["stress_ratio"]["se"]
    r = ref["stress_ratio"]
    return sp, se, sp - r["mean"], within(sp, se, r["mean"], r["se"])


def _series(summaries: dict, prefix: str, values):
    """The runs of one series found in ``summaries`` (keys ``prefix`` + value), each as ``(value,
    summary, _against(summary, last))``, and ``last``, the series' last run (None if none ran)."""
    found = [(v, summaries[f"{prefix}{v:g}"]) for v in values if f"{prefix}{v:g}" in summaries]
    if not found:
        return [], None
    last = found[-1][1]
    return [(v, s, _against(s, last)) for v, s in found], last


def _truncations(folder: Path, summary: dict, times) -> list[dict]:
    """s/p, the gap and the profiles from the first T of production of one run."""
    from comparison.measure.extract import extract_run
    from dem import stats
    from dem.bb.policy import wall_series as _series
    from dem.runfolder import RunFolder

    rf = RunFolder.open(folder)
    ser = _series(rf.table("walls.dat"), summary["wall_area"])
    t0 = summary["t_steady"]
    full = extract_run(rf, reader="numpy")
    yb, yt = rf.y_walls
    core = (full.y > yb + 1.5) & (full.y < yt - 1.5)
    steps_total = summary["steps"]
    out = []
    for T in times:
        m = (ser["t"] > t0 + 1e-9) & (ser["t"] <= t0 + T + 1e-9)
        sp = stats.estimate(ser["s_over_p"][m])
        gap = stats.estimate(ser["gap"][m])
        stop = int(round((t0 + T) / summary["dt"]))
        try:
            part = extract_run(rf, reader="numpy", stop_step=stop)
            d_nu = float(np.sqrt(np.nanmean((part.nu[core] - full.nu[core]) ** 2)))
            d_u = float(np.sqrt(np.nanmean(((part.u[core] - full.u[core]) / BASE["U"]) ** 2)))
            se_nu = float(np.nanmean(part.se("nu")[core]))
            se_u = float(np.nanmean(part.se("u")[core]) / BASE["U"])
        except Exception as exc:  # noqa: BLE001 - too few frames for a profile
            d_nu = d_u = se_nu = se_u = math.nan
            print(f"  (no profile at T = {T:g}: {exc})")
        step_T = stop
        wall = summary["wall_time_s"] * step_T / steps_total
        out.append({"T": T, "wall_s": wall, "sp": sp.mean, "sp_se": sp.se, "gap": gap.mean, "gap_se": gap.se,
                    "d_nu": d_nu, "d_u": d_u, "se_nu": se_nu, "se_u": se_u})
    last = out[-1]
    for r in out:
        r["d_sp"] = r["sp"] - last["sp"]
        r["d_gap"] = r["gap"] - last["gap"]
    return out


#: The columns of the DEM tables: (header, the row's key or a function of the row, format); the
#: header is right-aligned to the format's width, a true/false value printed as True/False.
TIME_COLUMNS = (("T", "T", "6.0f"), ("wall s", "wall_s", "7.1f"), ("s/p", "sp", "8.4f"), ("se", "sp_se", "7.4f"),
                ("se/sp", lambda r: r["sp_se"] / r["sp"], "6.3f"), ("d s/p", "d_sp", "+8.4f"), ("gap", "gap", "7.3f"),
                ("se", "gap_se", "6.3f"), ("d gap", "d_gap", "+7.3f"), ("d nu", "d_nu", "7.4f"),
                ("se nu", "se_nu", "7.4f"), ("d u/U", "d_u", "7.4f"), ("se u/U", "se_u", "7.4f"))
SIZE_COLUMNS = (("area", "area", "6.0f"), ("n", "n_flow", "5d"), ("wall s", "wall_s", "7.0f"), ("s/p", "sp", "8.4f"),
                ("se", "sp_se", "7.4f"), ("d s/p", "d_sp", "+8.4f"), ("2se?", "within_2se", ">5"),
                ("gap", "gap", "7.3f"), ("gap/H", lambda r: r["gap"] / BASE["H"], "7.4f"),
                ("wall s per t", "wall_per_time", "12.3f"))
STIFFNESS_COLUMNS = (("k", "k", "8.0e"), ("wall s", "wall_s", "7.0f"), ("s/p", "sp", "8.4f"), ("se", "sp_se", "7.4f"),
                     ("d s/p", "d_sp", "+8.4f"), ("2se?", "within_2se", ">5"), ("gap", "gap", "7.3f"),
                     ("d gap", "d_gap", "+7.3f"), ("max overlap", "max_overlap", "11.2e"),
                     ("in regime", "in_regime", ">9"))


def _print_table(title: str, columns, rows: list[dict]) -> None:
    """Print ``rows`` under ``title``, a line a row, in ``columns`` (see TIME_COLUMNS)."""
    print(f"\n-- {title} --")
    print(" ".join(head.rjust(int(re.match(r"\D*(\d+)", fmt).group(1))) for head, _, fmt in columns))
    for r in rows:
        cells = []
        for _, key, fmt in columns:
            v = r[key] if isinstance(key, str) else key(r)
            cells.append(format(str(v) if isinstance(v, bool) else v, fmt))
        print(" ".join(cells))


def dem_part(out: Path, quick: bool) -> dict:
    g = dict(A_LONG=A_LONG, T_LONG=T_LONG, T_SIZE=T_SIZE, AREAS=AREAS, STIFFNESS=STIFFNESS, A_STIFF=A_STIFF)
    if quick:
        g.update(QUICK)
    runs = out / "runs"
    jobs = {"long": _scene("evr-long", max_time=g["T_LONG"], wall_area=g["A_LONG"])}
    for a in g["AREAS"]:
        jobs[f"area{a:g}"] = _scene(f"evr-area{a:g}", wall_area=a, max_time=g["T_SIZE"])
    for k in g["STIFFNESS"]:
        jobs[f"k{k:g}"] = _scene(f"evr-k{k:g}", stiffness=k, max_time=g["T_SIZE"], wall_area=g["A_STIFF"])
    same = {}   # one run per distinct scene (k = 1e4 at A_STIFF is also a system-size point)
    for key, s in list(jobs.items()):
        twin = next((k2 for k2, s2 in jobs.items() if k2 != key and k2 not in same and s2.physics() == s.physics()), None)
        if twin is not None and key not in same.values():
            same[key] = twin
            del jobs[key]
    print(f"\n== DEM: {len(jobs)} runs, two at a time (np = 1 each) ==", flush=True)
    t0 = time.perf_counter()
    summaries = {}
    with cf.ThreadPoolExecutor(max_workers=2) as pool:
        fut = {pool.submit(_run, s, runs): key for key, s in jobs.items()}
        for f in cf.as_completed(fut):
            try:
                summaries[fut[f]] = f.result()
            except Exception as exc:  # noqa: BLE001 - report and go on
                print(f"  {fut[f]}: FAILED: {str(exc).splitlines()[0]}")
    for key, twin in same.items():
        if twin in summaries:
            summaries[key] = summaries[twin]
    print(f"  all runs: {time.perf_counter() - t0:.0f} s", flush=True)
    res = {"settings": {k: list(v) if isinstance(v, tuple) else v for k, v in g.items()}}

    # simulated time
    if "long" in summaries:
        s = summaries["long"]
        folder = runs / f"evr-long-{jobs['long'].short_hash}"
        times = [T for T in (10, 20, 40, 80, 160, 320) if T < s["t_production"]] + [s["t_production"]]
        tr = _truncations(folder, s, times)
        res["time"] = tr
        res["long_n_flow"] = s["n_flow"]
        _print_table(f"DEM against simulated time (one run of {s['n_flow']} spheres, {g['A_LONG']:g} d^2: its first T "
                     "of production; distances to the whole run)", TIME_COLUMNS, tr)
    # system size
    series, _ = _series(summaries, "area", g["AREAS"])
    if series:
        rows = [{"area": a, "n_flow": s["n_flow"], "wall_s": s["wall_time_s"], "sp": sp, "sp_se": se, "d_sp": d,
                 "within_2se": ok, "gap": s["gap"]["mean"], "gap_se": s["gap"]["se"],
                 "wall_per_time": s["wall_time_s"] / (s["t_steady"] + s["t_production"])}
                for a, s, (sp, se, d, ok) in series]
        _print_table("DEM against system size (distance to the largest)", SIZE_COLUMNS, rows)
        res["size"] = rows
    # stiffness
    series, stiff = _series(summaries, "k", g["STIFFNESS"])
    if series:
        rows = [{"k": k, "wall_s": s["wall_time_s"], "sp": sp, "sp_se": se, "d_sp": d, "within_2se": ok,
                 "gap": s["gap"]["mean"], "d_gap": s["gap"]["mean"] - stiff["gap"]["mean"],
                 "max_overlap": s["regime"]["max_overlap"], "in_regime": s["regime"]["in_theory_regime"]}
                for k, s, (sp, se, d, ok) in series]
        _print_table("DEM against contact stiffness (distance to the stiffest)", STIFFNESS_COLUMNS, rows)
        res["stiffness"] = rows
    _plot_dem(res, out / "dem_error_vs_runtime.png")
    return res


def _plot_dem(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    if "time" in res:
        tr = res["time"][:-1]
        T = [r["T"] for r in tr]
        W = [r["wall_s"] for r in tr]
        a = axes[0]
        a.loglog(T, [r["sp_se"] / r["sp"] for r in tr], "o-", label="s.e. of s/p / s/p")
        a.loglog(T, [max(abs(r["d_sp"]) / r["sp"], 1e-5) for r in tr], "s--", label="|s/p - longest| / s/p")
        a.loglog(T, [r["gap_se"] / r["gap"] for r in tr], "o-", label="s.e. of gap / gap")
        a.loglog(T, [max(abs(r["d_gap"]) / r["gap"], 1e-6) for r in tr], "s--", label="|gap - longest| / gap")
        a.set_xlabel("production time T, d (rho/p)^1/2")
        a.set_ylabel("relative error")
        a.legend(fontsize=7)
        b = axes[1]
        b.loglog(W, [r["d_nu"] for r in tr], "o-", label="RMS nu - longest (core)")
        b.loglog(W, [r["se_nu"] for r in tr], "o:", label="mean s.e. of nu")
        b.loglog(W, [r["d_u"] for r in tr], "s-", label="RMS u/U - longest (core)")
        b.loglog(W, [r["se_u"] for r in tr], "s:", label="mean s.e. of u/U")
        b.set_xlabel("wall time, s (1 core)")
        b.legend(fontsize=7)
    # s/p against the size and the stiffness, each point marked with its wall time
    for a, series, x, xlabel, note in (
            (axes[2], "size", "n_flow", "flowing spheres (H = 10; wall area x 10)", lambda r: f"{r['wall_s']:.0f} s"),
            (axes[3], "stiffness", "k", "stiffness k/(p d)",
             lambda r: f"{r['wall_s']:.0f} s, overlap {r['max_overlap']:.1g}")):
        if series not in res:
            continue
        rows = res[series]
        a.errorbar([r[x] for r in rows], [r["sp"] for r in rows], yerr=[r["sp_se"] for r in rows], fmt="o-",
                   capsize=3)
        a.set_xscale("log")
        a.set_xlabel(xlabel)
        a.set_ylabel("s/p")
        for r in rows:
            a.annotate(note(r), (r[x], r["sp"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    _save(fig, path)


def recommend(th: dict | None, dm: dict | None) -> list[str]:
    lines = []
    if th:
        tol = th.get("recommended_tol")
        names = ", ".join(_cases(th))
        lines.append(f"theory: tol = 1e-10 (the default) costs {', '.join(f'{t:.1f}' for t in th['default_tol_ms'])} ms "
                     f"of CPU for {names}; the loosest tolerance with every error below 1e-8 is "
                     f"{tol:.0e}" if tol else "theory: no tolerance tried reaches 1e-8 in every case")
    if dm and "time" in dm:
        tr = dm["time"]
        for target in (0.02, 0.01):
            ok = [r for r in tr[:-1] if r["sp_se"] / r["sp"] <= target and abs(r["d_sp"]) <= 2 * r["sp_se"]]
            if ok:
                r = ok[0]
                lines.append(f"DEM: s/p to {100 * target:g} % (1 s.e.) at {dm['long_n_flow']} flowing spheres needs T >= {r['T']:g} "
                             f"(about {r['wall_s']:.0f} s on 1 core here); target_se = {target:g} stops there by itself")
            else:
                lines.append(f"DEM: no truncation of the longest run reaches {100 * target:g} % with its distance "
                             f"within 2 s.e.")
        ok = [r for r in tr[:-1] if r["d_nu"] <= 0.01]
        if ok:
            lines.append(f"DEM: nu profile within 0.01 (RMS) of the longest run from T = {ok[0]['T']:g}")
    if dm and "size" in dm:
        ok = [r for r in dm["size"] if r["within_2se"]]
        if ok:
            lines.append(f"DEM: the smallest wall area whose s/p is within 2 s.e. of the largest system's is "
                         f"{ok[0]['area']:g} d^2 ({ok[0]['n_flow']} spheres at H = 10)")
    if dm and "stiffness" in dm:
        ok = [r for r in dm["stiffness"] if r["within_2se"] and r["in_regime"]]
        if ok:
            lines.append(f"DEM: the softest stiffness within 2 s.e. of the stiffest and in the regime of the theory "
                         f"is k = {ok[0]['k']:g} p d (max overlap {ok[0]['max_overlap']:.2g} d)")
    return lines


def main(argv=None):
    ap = parser(__doc__, "out/error_vs_runtime", parts=True)
    ap.add_argument("--quick", action="store_true", help="shorter DEM runs (a smoke test of the script)")
    args = ap.parse_args(argv)
    out = make_folder(args.out)
    t0 = time.perf_counter()
    th = None if args.no_theory else theory_part(out)
    dm = None if args.no_dem else dem_part(out, args.quick)
    rec = recommend(th, dm)
    print("\n== recommended ==")
    for line in rec:
        print("- " + line)
    from theory.kit.numfmt import to_json

    atomic_write(out / "error_vs_runtime.json", to_json({"theory": th, "dem": dm, "recommended": rec}) + "\n")
    print(f"\nwrote {out}/error_vs_runtime.json, theory_work_precision.png, dem_error_vs_runtime.png "
          f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    run_with_page("error-vs-runtime", "Error against run time: theory and DEM", main)
