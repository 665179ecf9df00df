"""The SS steady-state test replayed on finished runs: blocking errors alone against nu's wander floor.

    python benchmarks/ss_steady.py [RUN_SET ...]      (default runs/ssset runs/ss)

For every finished SS run folder under the sets given, the shear-phase decisions of the harness
(:func:`dem.ss.policy.decide`) are made again at every segment boundary from the rows of ss.dat
and diag.dat up to it, as the policy sees them while LAMMPS runs, twice: with the errors of the
window means from blocking alone (``wander = 0``) and with nu's error floored by the height
controller's wander (``wander = NU_WANDER``, the harness's rule).  The first replay gives the
run's own production start back for a run made with it, the second for a run made with the
floor (checked against state.json; a run that reached S_SHEAR_MAX starts production there).  Where a rule would go on past the run's own production start, the
replay goes on in the production rows (the same shear under the same controller); a run that
reaches S_SHEAR_MAX without a verdict starts production at the limit.

Printed, per run:

1. the strain of shear at which production starts (blocking errors alone / with the floor) and
   the strain saved;
2. the check of the new start: s/p and nu over the rows from the new production start to the
   run's own (when at least one window), and over a production as long as the run's from the
   new start, against the run's own production values (summary.json), in combined standard
   errors (z);
3. the honesty of the test in the steady part (the pairs of windows that start after the run's
   own production start): the rms of (difference of the window means)/(combined error) for nu
   with either error and for s/p, the fraction of pairs beyond STEADY_SIGMAS, the fraction of
   pairs the whole test (s/p, nu, P_yy) accepts, and nu's window error (blocking, floor) beside
   the window-to-window scatter of nu;
4. the transient at the start of shear: the first pair of windows (from the shear start) and
   the verdicts on it, nu's difference in combined errors with the floor, and P_yy over it.

No LAMMPS: the decisions are pure functions of the tables.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, run_with_page
from dem import stats
from dem.runfolder import read_phases, read_table
from dem.ss import deck as deckmod
from dem.ss import policy
from theory.kit.scene import Scene

DEFAULT_SETS = (ROOT / "runs" / "ssset", ROOT / "runs" / "ss")


def load_run(folder: Path) -> dict | None:
    """The tables, phase marks, state and summary of a finished SS run folder (None if it is not one)."""
    need = ("scene.toml", "ss.dat", "diag.dat", "phases.txt", "state.json", "summary.json")
    if not all((folder / f).is_file() for f in need):
        return None
    summary = json.loads((folder / "summary.json").read_text())
    if summary.get("case") != "SS" or not summary.get("complete"):
        return None
    scene = Scene.load(folder / "scene.toml")
    p = deckmod.plan(scene)
    a = read_table(folder / "ss.dat", deckmod.SS_COLUMNS)
    d = read_table(folder / "diag.dat", deckmod.DIAG_COLUMNS)
    ser = {c: a[:, k] for k, c in enumerate(deckmod.SS_COLUMNS)}
    ser["t"] = ser["time"]
    ser["nu"] = policy.nu_at_steps(d, ser["step"])
    first = {}
    for ev, st, tt in read_phases(folder / "phases.txt"):
        first.setdefault(ev, (st, tt))
    state = json.loads((folder / "state.json").read_text())
    return {"folder": folder, "scene": scene, "plan": p, "ser": ser, "first": first, "state": state,
            "summary": summary, "win": policy.window(p)}


def replay(run: dict, wander: float) -> tuple[int, bool]:
    """The segment boundary at which shear ends under the rule with `wander`, and whether the
    test found steady state there (False: S_SHEAR_MAX, or the end of the tables)."""
    ser, p, first = run["ser"], run["plan"], run["first"]
    s0, t0 = first["shear"]
    t_limit = t0 + policy.S_SHEAR_MAX / p.gamma_dot
    shear = {"shear": first["shear"]}
    scan = None
    bounds = [int(s) for s in ser["step"] if int(s) % p.n_seg == 0 and int(s) > s0]
    for S in bounds:
        d = policy.decide(ser, ser["nu"], S, "shear", shear, run["win"], p, 0, 0, scan, wander=wander)
        scan = d["scan_from"]
        if d["steady"]:
            return S, True
        if d["t_now"] >= t_limit - 1e-9:  # the deck's shear loop ends at s_shear_end
            return S, False
    return bounds[-1], False


def time_at(run: dict, step: int) -> float:
    ser = run["ser"]
    return float(ser["t"][np.searchsorted(ser["step"], step, side="right") - 1])


def strain_at(run: dict, step: int) -> float:
    return (time_at(run, step) - run["first"]["shear"][1]) * run["plan"].gamma_dot


def compare(run: dict, t_a: float, t_b: float) -> dict | None:
    """s/p and nu over (t_a, t_b] against the run's own production values: z in combined errors."""
    ser, summ = run["ser"], run["summary"]
    m = (ser["t"] > t_a) & (ser["t"] <= t_b) & np.isfinite(ser["nu"])
    if (t_b - t_a) < run["win"] - 1e-9 or m.sum() < stats.MIN_BLOCKS:
        return None
    sp = policy.ratio_estimate(-ser["Pxy"][m], ser["Pyy"][m])
    nu = stats.estimate(ser["nu"][m])
    nu_se = max(nu.se, policy.nu_wander_se(ser["nu"][m], ser["Pyy"][m], (t_b - t_a) * run["plan"].gamma_dot))
    sp0, nu0 = summ["stress_ratio"], summ["volume_fraction"]
    return {"z_sp": (sp["mean"] - sp0["mean"]) / math.hypot(sp["se"], sp0["se"]),
            "z_nu": (nu.mean - nu0["mean"]) / math.hypot(nu_se, nu0["se"])}


def pair_z(run: dict, start: float) -> dict:
    """The two windows from `start`: the differences of their means over the combined errors,
    nu with blocking alone and with the floor, s/p; the verdict of the whole test with either."""
    ser, win, p = run["ser"], run["win"], run["plan"]
    t = ser["t"]
    ok = np.isfinite(ser["nu"])
    t, nu, pyy = t[ok], ser["nu"][ok], ser["Pyy"][ok]
    sp = -ser["Pxy"][ok] / pyy
    a = (t > start) & (t <= start + win)
    b = (t > start + win) & (t <= start + 2 * win)
    strain = win * p.gamma_dot
    na, nb = stats.blocked_se(nu[a]), stats.blocked_se(nu[b])
    floor = policy.nu_wander_se(nu[b], pyy[b], strain)  # the policy's floor of the pair
    sa, sb = stats.blocked_se(sp[a]), stats.blocked_se(sp[b])
    dnu = nb.mean - na.mean
    z_old = dnu / math.hypot(na.se, nb.se)
    z_new = dnu / math.hypot(max(na.se, floor), max(nb.se, floor))
    z_sp = (sb.mean - sa.mean) / math.hypot(sa.se, sb.se)
    press = policy.pressure_settled(t, pyy, start, win)
    lim = stats.STEADY_SIGMAS
    m2 = (t > start) & (t <= start + 2 * win)
    return {"z_old": z_old, "z_new": z_new, "z_sp": z_sp, "press": press, "pyy": float(pyy[m2].mean()),
            "ok_old": abs(z_sp) <= lim and abs(z_old) <= lim and press,
            "ok_new": abs(z_sp) <= lim and abs(z_new) <= lim and press,
            "se_blk": 0.5 * (na.se + nb.se), "se_floor": floor, "dnu": dnu}


def steady_part(run: dict) -> list[dict]:
    """pair_z for every pair of windows (half a window apart) that starts after the run's own
    production start."""
    t_end = float(run["ser"]["t"][-1])
    start, out = run["first"]["prod"][1], []
    while start + 2 * run["win"] <= t_end + 1e-12:
        out.append(pair_z(run, start))
        start += run["win"] / 2
    return out


def rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x))) if len(x) else math.nan


def label(run: dict) -> str:
    sc = run["scene"]
    return f"N={sc.dem.n_spheres} mu={sc.mu:g} I={sc.I:g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="*", type=Path, default=list(DEFAULT_SETS), help="folders of SS run folders")
    args = ap.parse_args(argv)
    runs = []
    for root in args.sets:
        for f in sorted(Path(root).iterdir()) if Path(root).is_dir() else []:
            r = load_run(f)
            if r is not None:
                runs.append(r)
    if not runs:
        print("no finished SS runs under " + ", ".join(map(str, args.sets)))
        return 1
    lim = stats.STEADY_SIGMAS
    print(f"SS steady test replayed on {len(runs)} finished runs: windows of {policy.WINDOW_STRAIN} strain "
          f"(at least {policy.T_WINDOW_MIN} time units), STEADY_SIGMAS = {lim:g}, S_SHEAR_MAX = "
          f"{policy.S_SHEAR_MAX:g}; nu's error floor NU_WANDER nu GAIN W se(P_yy) (the later window's P_yy), NU_WANDER = "
          f"{policy.NU_WANDER:.4f}, GAIN = {deckmod.GAIN:g}.")
    print("'blocking': the errors of the window means from blocking alone; 'floor': nu's floored by the "
          "controller's wander (the harness's rule).  '*': production at S_SHEAR_MAX, no verdict.\n")

    print("1-2. Production start (strain of shear) and its check against the run's own production")
    print(f"{'run':<24} {'set':<6} {'blocking':>9} {'floor':>7} {'saved':>6}   {'z s/p, nu (extra rows)':>22}"
          f"   {'z s/p, nu (same length)':>23}")
    saved_by_set, saved_mu05 = {}, 0.0
    given_back = {"blocking": 0, "floor": 0, "neither": 0}
    checks = []
    for r in runs:
        s_old, f_old = replay(r, 0.0)
        s_new, f_new = replay(r, policy.NU_WANDER)
        own = r["state"]["step_prod_begin"]
        given_back["blocking" if s_old == own else "floor" if s_new == own else "neither"] += 1
        g_old, g_new = strain_at(r, s_old), strain_at(r, s_new)
        saved = g_old - g_new
        setname = r["folder"].parent.name
        saved_by_set[setname] = saved_by_set.get(setname, 0.0) + saved
        if setname == "ssset" and r["scene"].mu == 0.5:
            saved_mu05 += saved
        t_new, t_old = time_at(r, s_new), time_at(r, s_old)
        extra = compare(r, t_new, t_old)
        t_prod = float(r["summary"]["t_production"])
        same = compare(r, t_new, t_new + t_prod) if s_new != s_old else None
        checks += [c for c in (extra, same) if c is not None]
        fmt = (lambda c: f"{c['z_sp']:+6.2f} {c['z_nu']:+6.2f}" if c else f"{'-':>13}")
        print(f"{label(r):<24} {setname:<6} {g_old:8.2f}{'*' if not f_old else ' '} {g_new:6.2f}{'*' if not f_new else ' '}"
              f" {saved:6.2f}   {fmt(extra):>22}   {fmt(same):>23}")
    total = sum(saved_by_set.values())
    print(f"\nstrain of shear saved: mu = 0.5 set (ssset) {saved_mu05:.2f}; "
          + "; ".join(f"{k} {v:.2f}" for k, v in saved_by_set.items()) + f"; all sets {total:.2f}")
    print(f"the runs' own production starts (state.json) given back by the replay: "
          f"{len(runs) - given_back['neither']}/{len(runs)} (by the blocking errors' {given_back['blocking']}, "
          f"by the floor's {given_back['floor']}: the rule each run was made with)")
    if checks:
        zs = np.array([[c["z_sp"], c["z_nu"]] for c in checks])
        print(f"checks of the new starts: {len(checks)}, max |z| s/p {np.abs(zs[:, 0]).max():.2f}, "
              f"nu {np.abs(zs[:, 1]).max():.2f}; beyond {lim:g}: {int((np.abs(zs) > lim).sum())}")

    print("\n3. The steady part (pairs of windows from the run's own production start on): "
          "differences over combined errors")
    print(f"{'run':<24} {'pairs':>5} {'rms z nu':>9} {'floor':>6} {'s/p':>5}   {'>2: nu':>6} {'floor':>5} "
          f"{'s/p':>5}   {'accept':>6} {'floor':>5}   {'se nu blk':>9} {'floor':>7} {'scatter':>7}")
    pooled = []
    for r in runs:
        ps = steady_part(r)
        pooled += ps
        if not ps:
            print(f"{label(r):<24} {0:5d}")
            continue
        col = {k: np.array([q[k] for q in ps], float) for k in ps[0]}
        print(f"{label(r):<24} {len(ps):5d} {rms(col['z_old']):9.2f} {rms(col['z_new']):6.2f} {rms(col['z_sp']):5.2f}"
              f"   {np.mean(np.abs(col['z_old']) > lim):6.2f} {np.mean(np.abs(col['z_new']) > lim):5.2f}"
              f" {np.mean(np.abs(col['z_sp']) > lim):5.2f}   {np.mean(col['ok_old']):6.2f} {np.mean(col['ok_new']):5.2f}"
              f"   {np.median(col['se_blk']):9.1e} {np.median(col['se_floor']):7.1e} {rms(col['dnu']) / math.sqrt(2):7.1e}")
    col = {k: np.array([q[k] for q in pooled], float) for k in pooled[0]}
    print(f"{'all runs':<24} {len(pooled):5d} {rms(col['z_old']):9.2f} {rms(col['z_new']):6.2f} {rms(col['z_sp']):5.2f}"
          f"   {np.mean(np.abs(col['z_old']) > lim):6.2f} {np.mean(np.abs(col['z_new']) > lim):5.2f}"
          f" {np.mean(np.abs(col['z_sp']) > lim):5.2f}   {np.mean(col['ok_old']):6.2f} {np.mean(col['ok_new']):5.2f}")
    print(f"(honest errors: rms z 1, {100 * math.erfc(lim / math.sqrt(2)):.1f} % beyond {lim:g}; "
          f"'scatter': rms window-to-window difference of nu over 2^(1/2), the error a window should have)")
    print(f"s/p keeps its blocking errors: rms z {rms(col['z_sp']):.2f}, "
          f"{100 * np.mean(np.abs(col['z_sp']) > lim):.0f} % beyond {lim:g}, under its scatter as well (the z of "
          f"s/p in 1-2 carry the same, the runs' own production errors included); pairs accepted whole: "
          f"{100 * np.mean(col['ok_old']):.0f} % with blocking errors, {100 * np.mean(col['ok_new']):.0f} % with the floor")

    print("\n4. The transient: the first pair of windows of shear")
    print(f"{'run':<24} {'z nu floor':>10} {'z s/p':>6} {'<P_yy>':>7} {'P_yy ok':>7}   {'accept':>6} {'floor':>5}")
    n_taken = 0
    for r in runs:
        q = pair_z(r, r["first"]["shear"][1])
        n_taken += bool(q["ok_new"])
        print(f"{label(r):<24} {q['z_new']:+10.2f} {q['z_sp']:+6.2f} {q['pyy']:7.3f} {q['press']!s:>7}"
              f"   {bool(q['ok_old'])!s:>6} {bool(q['ok_new'])!s:>5}")
    print(f"first pairs accepted with the floor: {n_taken}/{len(runs)}")
    return 0


if __name__ == "__main__":
    run_with_page("ss-steady", "SS steady-state test: nu's error floor from the height controller's wander", main)
