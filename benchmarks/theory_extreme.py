"""Stiff and extreme cases of the theory, as a table; prints its numbers.

    python benchmarks/theory_extreme.py [--json FILE]

Each case is solved as a user would (``solve``, which falls back on continuation from a velocity
where a cold start is reliable, or ``sweep`` / continuation where stated).  Every result that
is labelled converged is then checked against an independent computation: a plain
``solve_bvp`` solve of the paper's equations in the variable ln(1 - nu/nu_s)
(``theory.reference.solve_log``, tol 1e-8, or 1e-10 where its own error at 1e-8 is larger
than the test) started 3 % off the answer, and
a re-solve on a mesh 1.5 times finer at a tighter tolerance.  A converged result that
disagrees with either by more than 1e-6 is a wrong answer and is flagged.  The regime column
says where a band is thinner than ``theory.solver.THIN_BAND_THICKNESS`` (1 d), where the
continuum assumption fails whatever the numerics say.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from benchmarks.common import run_with_page
from theory import reference, solve, sweep
from theory import solver as S
from theory.model import Model


def cases():
    m = Model()
    U_min = S.be_collapse_limit(m, math.pi / 4)["U_min"]
    yield "BB H=50 U=0.01 (centre within 1e-5 of nu_s)", lambda: solve("BB", 0.01, H=50.0), {"case": "BB", "U": 0.01, "H": 50.0}
    yield "EE U=2, bed at 0.99999 nu_s (bed within 6e-6 of nu_s)", lambda: S.continue_problem(
        S.make_problem("EE", 2.0, m), "bed_fraction", list(np.linspace(0.99, 0.99999, 12)), case="EE",
        max_nodes=S.NODES_MAX)[-1], None
    for case in ("EE", "BE", "BB"):
        for U in (0.001, 30.0):
            yield f"{case} U={U:g}", (lambda c=case, u=U: solve(c, u)), {"case": case, "U": U}
    for H in (2.0, 100.0):
        for U in (0.1, 1.0, 3.0):
            yield f"BB H={H:g} U={U:g}", (lambda h=H, u=U: solve("BB", u, H=h)), {"case": "BB", "U": U, "H": H}
    for case in ("EE", "BE", "BB"):
        yield f"{case} U=1 e=epsilon=0.99", (lambda c=case: solve(c, 1.0, e=0.99, epsilon=0.99)), \
            {"case": case, "U": 1.0, "e": 0.99, "epsilon": 0.99}
    for case in ("BE", "BB"):
        yield f"{case} U=1 psi=pi/24", (lambda c=case: solve(c, 1.0, psi=math.pi / 24)), \
            {"case": case, "U": 1.0, "psi": math.pi / 24}
    for f in (1.001, 1.01):
        yield f"BE U={f:g} U_min", (lambda ff=f: sweep("BE", [1.0, 0.5, 0.2, 0.15, ff * U_min])[-1]), \
            {"case": "BE", "U": f * U_min}


def independent_check(sol, spec):
    """Largest relative difference of s/p and delta to (a) solve_bvp and (b) a finer re-solve."""
    if spec is None:
        spec = {"case": sol.case, "U": sol.U}
    kw = {k: v for k, v in spec.items() if k not in ("case", "U")}
    model = Model(e=kw.get("e", 0.7), epsilon=kw.get("epsilon", 0.53), nu_s=kw.get("nu_s", 0.587))
    if sol._problem is not None:
        model = sol._problem.model
    diffs = {}
    fine = solve(spec["case"], spec["U"], tol=1e-12, nodes=int(1.5 * sol.nodes), guess=sol, model=model,
                 **{k: v for k, v in kw.items() if k in ("psi", "H")})
    if fine.converged:
        diffs["finer mesh"] = max(abs(fine.stress_ratio / sol.stress_ratio - 1), abs(fine.thickness / sol.thickness - 1))
    xi, y, p = reference.to_log_guess(reference.guess_from(sol, n_mesh=81), model)
    try:
        for tol in (1e-8, 1e-10):  # solve_bvp's own error at tol 1e-8 can exceed 1e-6 (thin bands): then tighter
            s, d, res = reference.solve_log(spec["case"], spec["U"], model, psi=kw.get("psi", math.pi / 4),
                                            H=kw.get("H", 10.0), guess=(xi, y, (p[0] * 1.03, p[1] * 0.97)),
                                            tol=tol, max_nodes=200000)
            diff = max(abs(s / sol.stress_ratio - 1), abs(d / sol.thickness - 1))
            if res.status != 0 or diff <= 1e-6:
                break
        if res.status == 0:
            diffs["solve_bvp" if tol == 1e-8 else "solve_bvp (tol 1e-10)"] = diff
        else:
            diffs["solve_bvp"] = f"did not converge ({res.message[:40]})"
    except Exception as exc:  # the baseline may fail where ours succeeds; that is information
        diffs["solve_bvp"] = f"failed: {type(exc).__name__}"
    return diffs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", help="also write the table as JSON here")
    args = ap.parse_args()
    rows = []
    print(f"{'case':52} {'status':14} {'regime':9} {'it':>3} {'nodes':>5} {'ms':>8} {'residual':>9} {'s/p':>9} "
          f"{'delta/d':>10} {'nu_s-nu_max':>11}  independent check")
    for name, fn, spec in cases():
        t = time.perf_counter()
        sol = fn()
        ms = 1e3 * (time.perf_counter() - t)
        check = independent_check(sol, spec) if sol.converged else {}
        numeric = [v for v in check.values() if isinstance(v, float)]
        wrong = sol.converged and any(v > 1e-6 for v in numeric)
        gap = (sol._problem.model.nu_s - float(np.max(sol.nu))) if sol.converged else math.nan
        row = {"case": name, "status": sol.status, "iterations": sol.iterations, "nodes": sol.nodes,
               "time_ms": ms, "residual": sol.residual, "stress_ratio": sol.stress_ratio,
               "thickness": sol.thickness, "nu_s_minus_nu_max": gap, "check": check, "wrong": wrong,
               "message": sol.message, "regime": sol.regime, "regime_message": sol.regime_message}
        rows.append(row)
        txt = ", ".join(f"{k} {v:.1e}" if isinstance(v, float) else f"{k} {v}" for k, v in check.items())
        if not sol.converged:
            txt = sol.message
        print(f"{name:52} {sol.status:14} {sol.regime:9} {sol.iterations:3d} {sol.nodes:5d} {ms:8.1f} {sol.residual:9.1e} "
              f"{sol.stress_ratio:9.5f} {sol.thickness:10.4g} {gap:11.2e}  {'WRONG ' if wrong else ''}{txt}")
    n_conv = sum(r["status"] == "converged" for r in rows)
    n_wrong = sum(r["wrong"] for r in rows)
    n_thin = sum(r["regime"] == "thin_band" for r in rows)
    n_none = sum(r["status"] == "no_solution" for r in rows)
    print(f"\n{n_conv} of {len(rows)} converged ({n_thin} of all flagged thin_band: delta < "
          f"{S.THIN_BAND_THICKNESS:g} d, continuum assumption fails); {n_none} no_solution; "
          f"{len(rows) - n_conv - n_none} other; {n_wrong} converged results disagree with an independent check")
    print(f"{n_conv - n_wrong + n_none} of {len(rows)} converged and checked, or without a solution and saying where "
          f"its limit is (no_solution); {len(rows) - n_conv - n_none} stopped for a numerical reason")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=str)


if __name__ == "__main__":
    run_with_page("theory-extreme", "The theory on extreme cases", main)
