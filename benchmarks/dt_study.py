"""Time-step study: how coarse may dt = t_c/X be before the DEM answers change?

    python benchmarks/dt_study.py [--out runs/dt-study] [--np 1] [--timesteps 100,50,25,15]
                                  [--scenes bb,ss-mu0.5-i0.5,...] [--quick] [--no-collisions]
                                  [--seeds 1,2 --seeds-at 15,25 [--seed-scenes bb,...]]
                                  [--no-run] [--lock FILE] [--lmp PATH] [--no-page]

Every DEM run goes through the command line, ``shearband dem run ... --timestep X --json --out
OUT``, and is read back from its run folder's ``summary.json`` (the stable contract); the dumps
(the SS energy balance, the collisions) are read by the project's reader, ``dem.dumps``.  A scene
already finished in ``--out`` is read back, not run again: the harness returns a finished folder
of the same scene as it is.

Scenes (``--scenes``, comma-separated keys; default all, in this order):

* ``bb``: the default BB scene, ``inputs/validate-bb-small.toml``;
* ``ss-mu0.5-i0.5``, ``ss-mu0.5-i0.05``, ``ss-mu0-i0.5``, ``ss-mu0-i0.05``: homogeneous simple
  shear, ``--case SS --I I --mu MU --n-spheres 500 --target-se 0.02`` (mu = 0 with
  ``--nu-s 0.636``, which the command line requires for a frictionless material).

``--quick`` is ``--scenes bb --timesteps 100,50`` (collisions at every X of ``--timesteps``).
``--no-run`` starts no DEM run: it reads back what is finished in ``--out`` and lists the rest as
not run.  ``--seeds`` runs seed replicates (``--seed N``) of the ``--seed-scenes`` at the X of
``--seeds-at`` (``X`` with the seeds of ``--seeds``, ``X:1+2`` with its own): the spread of s/p
between seeds at one dt, beside the reported errors.

For each run: s/p and its standard error (``stress_ratio``), nu and T, the energy closure, the
largest overlap, the particle-steps and the wall time.

* BB: nu and T^(1/2) are the core means of ``shearband compare RUN --json`` (its rows
  ``nu (core)``, ``T^1/2 (core)``), and the energy closure is that command's ``energy`` block
  (power put in by the top wall against the dissipation in all contacts, from the contact dump
  with spins: ``(power_in - dissipation_total)/power_in``).
* SS: nu and T are the summary's ``volume_fraction`` and ``temperature``.  The summary holds no
  energy balance, so it is measured here from the run's dumps: power in ``-P_xy gamma_dot =
  (s/p) P_yy gamma_dot`` per unit volume (summary), dissipation in the normal dashpots,
  ``-sum (f_n - k_n overlap) v_n / V`` over the pairs of each ``contacts.dump`` frame, with the
  relative normal velocity from ``production.dump`` at the same step (Lees-Edwards images get
  ``gamma_dot L_y`` in x).  Frictionless runs dissipate only there, so their closure is
  ``(power - D_n)/power``; frictional SS dumps carry no spins, so the tangential part cannot be
  measured and only ``D_n/power`` is given.
* the largest overlap: the summary's ``regime.max_overlap``, the largest of the instantaneous
  values ``1 - min distance`` that diag.dat samples (every row, about 0.05 time units apart).
* particle-steps: all atoms (wall spheres included) times the summary's ``steps``.

Binary collisions at each X: a small LAMMPS input made of the pieces of the deck that
``shearband dem deck inputs/validate-bb-small.toml --timestep X`` writes (its parameter
variables, its contact lines from ``pair_style`` to ``timestep``, its ``nve/sphere`` and
``freeze`` fixes), as tests/test_dem_collision.py does, with pairs of spheres approaching at a
relative speed v: head on (flow-flow), oblique at 45 degrees (flow-flow, mu = 0.5 as in the
deck), and head on against a frozen bottom-wall sphere, each at PHASES = 32 impact phases (the
contact begins at j/32 of a step after a step: at coarse dt the realised e depends on it).  Every
step is dumped; the realised restitution is ``-(v_rel . n) after / (v_rel . n) before``, n the
line of centres at the last step before contact and the first after it; the decision takes the
mean over the phases (what a flow, whose collisions begin at any phase, sees).

Decision: a dt passes when every scene's s/p at that dt agrees with its s/p at t_c/100 within
one combined standard error, ``|a - b| <= (se_a^2 + se_b^2)^(1/2)``, and the realised
restitution of every head-on collision (flow-flow, flow-wall; mean over the phases) is within
0.5 % of the asked e.
The oblique collision's normal restitution differs from e at any dt (the line of centres turns
during the contact), so it is shown against its own t_c/100 value and does not decide.  The recommended X is the smallest one (largest dt)
for which it and every finer dt pass.  nu, T and the closure are shown beside, with their own
distances, and do not enter the decision.
"""

from __future__ import annotations

import math
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

from benchmarks.common import parser, write_results_page
from benchmarks.dt_runs import E_DECIDES, PHASES, SCENES, bb_row, collide, ss_row, summary_of

REFERENCE = 100.0
E_TOL = 0.005


def fmt(x, spec=".4f"):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def pm(m, s, spec=".4f"):
    if m is None or not math.isfinite(m):
        return "n/a"
    return f"{m:{spec}} ± {s:{spec.lstrip('+')}}" if s is not None and math.isfinite(s) else f"{m:{spec}}"


def distance(a, a_se, b, b_se):
    if a is None or b is None or a_se is None or b_se is None:
        return None
    c = math.hypot(a_se, b_se)
    return (a - b) / c if c > 0 else None


def main() -> None:
    ap = parser(__doc__, "runs/dt-study", np=True, page=True)
    ap.set_defaults(np=1)
    ap.add_argument("--timesteps", default="100,50,25,15", help="values of X, dt = t_c/X (default 100,50,25,15; "
                    "100 is the reference and is always run)")
    ap.add_argument("--scenes", default=",".join(SCENES), help=f"comma-separated subset of {', '.join(SCENES)}")
    ap.add_argument("--quick", action="store_true", help="only bb at t_c/100 and t_c/50")
    ap.add_argument("--no-collisions", action="store_true", help="leave out the binary collisions")
    ap.add_argument("--lock", default=None, help="run every LAMMPS process under `flock FILE` (a shared machine)")
    ap.add_argument("--lmp", default=None, help="the LAMMPS executable (default: the lmp beside this Python, else PATH)")
    ap.add_argument("--seeds", default="", help="seed replicates: comma-separated seeds; each scene of --scenes "
                    "runs again with --seed N at each X of --seeds-at (after the main matrix), and is shown beside")
    ap.add_argument("--seed-scenes", default=None, help="the scenes of the seed replicates (default: --scenes)")
    ap.add_argument("--seeds-at", default="", help="the X values of the seed replicates, each with --seeds or "
                    "with its own seeds after a colon (e.g. 100:1,25,15)")
    ap.add_argument("--no-run", action="store_true", help="start no DEM run: read back the runs finished in --out "
                    "and list the others as not run")
    args = ap.parse_args()
    if args.quick:
        args.scenes, args.timesteps = "bb", "100,50"
    xs = sorted({float(v) for v in args.timesteps.split(",")} | {REFERENCE}, reverse=True)
    keys = [k.strip() for k in args.scenes.split(",") if k.strip()]
    for k in keys:
        if k not in SCENES:
            raise SystemExit(f"--scenes: unknown scene {k!r}; known: {', '.join(SCENES)}")
    args.out = args.out.resolve()
    lmp = args.lmp or (str(Path(sys.executable).parent / "lmp") if (Path(sys.executable).parent / "lmp").exists()
                       else shutil.which("lmp"))
    load0 = os.getloadavg()
    t_start = time.perf_counter()

    coll = {}
    if not args.no_collisions:
        for x in xs:
            coll[x] = collide(x, args, lmp)
            print(f"collisions at t_c/{x:g}: " + ", ".join(
                f"{p['kind']} v={p['v']:g}: e={p['e_mean']:.5f} ({p['e_min']:.4f}..{p['e_max']:.4f})"
                for p in coll[x]["summary"]), flush=True)

    res: dict = {}
    for k in keys:
        for x in xs:
            s = summary_of(k, x, args)
            if s is None:
                continue
            res[(k, x)] = bb_row(s) if k == "bb" else ss_row(s)
            res[(k, x)]["folder"] = Path(s["run_folder"]).name

    seeds = [int(v) for v in args.seeds.split(",") if v.strip()]
    seeds_at = []                     # (X, its seeds): "X" takes --seeds, "X:1+2" its own
    for v in (v.strip() for v in args.seeds_at.split(",") if v.strip()):
        xv, _, own = v.partition(":")
        seeds_at.append((float(xv), [int(s) for s in own.split("+")] if own else seeds))
    seeds_at.sort(key=lambda i: -i[0])
    rep: dict = {}
    for k in (keys if args.seed_scenes is None else [v.strip() for v in args.seed_scenes.split(",") if v.strip()]):
        if k not in SCENES:
            raise SystemExit(f"--seed-scenes: unknown scene {k!r}")
        for x, x_seeds in seeds_at:
            for sd in x_seeds:
                kk = f"{k}@seed{sd}"
                s = summary_of(kk, x, args)
                if s is None:
                    continue
                rep[(k, x, sd)] = {"sp": s["stress_ratio"]["mean"], "sp_se": s["stress_ratio"]["se"],
                                   "reliable": s["stress_ratio"].get("se_reliable"),
                                   "wall_time_s": s["wall_time_s"], "stop": s["stop_reason"]}

    load1 = os.getloadavg()
    body = render(keys, xs, res, coll, args, load0, load1, time.perf_counter() - t_start, rep)
    print(body)
    if not args.no_page:
        print("wrote", write_results_page("dt-study", "Time-step study: dt = t_c/X", body))


def render(keys, xs, res, coll, args, load0, load1, elapsed, rep=None) -> str:
    L = []
    L.append("Each DEM run was made by `shearband dem run ... --timestep X --json` (dt = t_c/X, t_c the "
             "binary collision time of two flowing spheres) and read from its `summary.json`; the BB energy "
             "closure and core nu, T come from `shearband compare RUN --json`; the SS energy terms from the "
             "run's dumps (the script's docstring says how). `z` is the distance from the t_c/100 run of the same "
             "scene in combined standard errors, (a - b)/(se_a^2 + se_b^2)^(1/2).")
    L.append("")
    L.append(f"Load average at the start {load0[0]:.2f}, at the end {load1[0]:.2f} (1 min): the machine was "
             f"shared, so wall times are upper bounds for an idle machine; particle-steps measure the cost "
             f"without the load. This call took {elapsed:.0f} s (runs read back cost nothing).")
    L.append("")
    L.append("## DEM runs")
    L.append("")
    L.append("| scene | X | s/p | z(s/p) | n_eff(s/p) | nu | T | gap (BB, wall centre planes) | energy closure | "
             "max overlap | production | particle-steps | wall s | stop |")
    L.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for k in keys:
        ref = res.get((k, REFERENCE))
        for x in xs:
            r = res.get((k, x))
            if r is None:
                continue
            z = distance(r["sp"], r["sp_se"], ref["sp"], ref["sp_se"]) if ref and x != REFERENCE else None
            t_spec = ".5f"
            closure = pm(r["closure"], r["closure_se"], "+.4f") if r["closure"] is not None else r["closure_what"]
            flag = "" if r.get("sp_reliable") else " (≥)"
            zcell = f"{z:+.2f} ({100 * (r['sp'] / ref['sp'] - 1):+.1f} %)" if z is not None else ""
            L.append(f"| {k} | {x:g} | {pm(r['sp'], r['sp_se'])}{flag} | {zcell} | "
                     f"{fmt(r.get('sp_neff'), '.0f')} | {pm(r['nu'], r['nu_se'])} | {pm(r['T'], r['T_se'], t_spec)} | "
                     f"{pm(r['gap'], r['gap_se'], '.3f') if r['gap'] is not None else ''} | {closure} | "
                     f"{fmt(r['max_overlap'], '.5f')} | {r['production']} | {r['particle_steps']:.3g} | {fmt(r['wall_time_s'], '.0f')} | "
                     f"{r['stop']} |")
    L.append("")
    L.append("(≥): the summary's `se_reliable` is false (the blocking estimates had not levelled off, or "
             "fewer than 50 independent samples): the error is a lower bound. n_eff: the summary's number of "
             "independent samples of s/p. Production: BB in time units, SS in strain.")
    L.append("")
    L.append("T: BB, the core mean of T^(1/2) squared (no error given by compare); SS, the summary's T with its "
             "error. nu: BB, the core mean (no error); SS, the summary's. Energy closure: BB, "
             "(power in - dissipation)/power in of `compare --json`'s `energy` block; SS mu = 0, "
             "(power - normal dashpot dissipation)/power from the dumps; SS mu = 0.5, only D_n/P can be measured "
             "(the dumps carry no spins). Max overlap: the summary's `regime.max_overlap`, in d, the largest "
             "of diag.dat's instantaneous samples. Particle-steps: all atoms (wall spheres included) times steps.")
    L.append("")
    # other quantities' distances
    L.append("Distances of the other quantities from t_c/100 (in combined standard errors where both "
             "have one; else the relative difference):")
    L.append("")
    L.append("| scene | X | nu | T | gap / closure |")
    L.append("| --- | --- | --- | --- | --- |")
    for k in keys:
        ref = res.get((k, REFERENCE))
        if not ref:
            continue
        for x in xs:
            r = res.get((k, x))
            if r is None or x == REFERENCE:
                continue

            def d(q):
                zz = distance(r[q], r.get(q + "_se"), ref[q], ref.get(q + "_se"))
                if zz is not None:
                    low = r.get(q + "_reliable") is False or ref.get(q + "_reliable") is False
                    return f"z = {zz:+.2f}" + (" (an error a lower bound)" if low else "")
                if r[q] is None or ref[q] is None:
                    return "n/a"
                return f"{100 * (r[q] / ref[q] - 1):+.2f} %"
            last = d("gap") if k == "bb" else (
                f"closure z = {distance(r['closure'], r['closure_se'], ref['closure'], ref['closure_se']):+.2f}"
                if r["closure"] is not None and ref["closure"] is not None else "n/a")
            if k == "bb" and r["closure"] is not None and ref["closure"] is not None:
                last += f"; closure z = {distance(r['closure'], r['closure_se'], ref['closure'], ref['closure_se']):+.2f}"
            L.append(f"| {k} | {x:g} | {d('nu')} | {d('T')} | {last} |")
    L.append("")
    if coll:
        L.append("## Binary collisions")
        L.append("")
        e = next(iter(coll.values()))["e"]
        L.append(f"Asked e = {e:g}. Realised e = -(v_rel . n) after / (v_rel . n) before, from a LAMMPS input "
                 f"made of the default BB deck's contact lines at each X (see the docstring), for {PHASES} impact "
                 f"phases (contact beginning at j/{PHASES} of a step after a step, j = 0..{PHASES - 1}) of each kind "
                 f"and closing speed v: their mean, smallest and largest, the mean's relative error, the mean "
                 f"against the same collisions at t_c/100, and the steps in contact.")
        L.append("")
        L.append("| X | dt | collision | v | e mean | error of mean | e min | e max | mean vs t_c/100 | steps in contact |")
        L.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        ref = {(q["kind"], q["v"]): q["e_mean"] for q in coll[REFERENCE]["summary"]} if REFERENCE in coll else {}
        for x in xs:
            c = coll[x]
            for q in c["summary"]:
                r0 = ref.get((q["kind"], q["v"]))
                vs = f"{100 * (q['e_mean'] / r0 - 1):+.2f} %" if r0 else ""
                steps = (f"{q['steps_min']}" if q["steps_min"] == q["steps_max"]
                         else f"{q['steps_min']}-{q['steps_max']}")
                L.append(f"| {x:g} | {c['dt']:.3e} | {q['kind']} | {q['v']:g} | {q['e_mean']:.5f} | "
                         f"{100 * q['rel_error']:+.2f} % | {q['e_min']:.5f} | {q['e_max']:.5f} | {vs} | {steps} |")
        L.append("")
    if rep:
        L.append("## Seed replicates")
        L.append("")
        L.append("The same scene with `--seed N`. The plain runs' seed derives from the scene's hash, so it "
                 "differs with X, and with it the insertion and, in BB, the random wall arrays: a plain comparison "
                 "between two dt is also one between two wall realisations. A replicate is compared with the plain "
                 "t_c/100 run and with the same seed at t_c/100 (same walls, same insertion) when that ran; and at each X the scatter of s/p over the plain "
                 "run and its replicates (sample standard deviation) beside their mean reported standard error. "
                 "They do not enter the decision.")
        L.append("")
        L.append("| scene | X | seed | s/p | z vs plain t_c/100 | z vs the same seed at t_c/100 | stop |")
        L.append("| --- | --- | --- | --- | --- | --- | --- |")
        for (k, x, sd), r in sorted(rep.items(), key=lambda i: (i[0][0], i[0][2], -i[0][1])):
            ref = res.get((k, REFERENCE))
            z = distance(r["sp"], r["sp_se"], ref["sp"], ref["sp_se"]) if ref else None
            same = rep.get((k, REFERENCE, sd))
            zs = (f"{distance(r['sp'], r['sp_se'], same['sp'], same['sp_se']):+.2f} "
                  f"({100 * (r['sp'] / same['sp'] - 1):+.1f} %)" if same and x != REFERENCE else "")
            L.append(f"| {k} | {x:g} | {sd} | {pm(r['sp'], r['sp_se'])} | {fmt(z, '+.2f')} | {zs} | {r['stop']} |")
        L.append("")
        for k in keys:
            for x in sorted({i[1] for i in rep if i[0] == k}, reverse=True):
                vals = [r for (kk, xx, _), r in rep.items() if kk == k and xx == x]
                if (k, x) in res:
                    vals.append(res[(k, x)])
                if len(vals) > 1:
                    sps = [v["sp"] for v in vals]
                    L.append(f"- {k} at t_c/{x:g}: {len(vals)} runs, mean s/p {statistics.mean(sps):.4f}, scatter "
                             f"{statistics.stdev(sps):.4f} against a mean reported s.e. "
                             f"{statistics.mean(v['sp_se'] for v in vals):.4f}; the mean's z against t_c/100: "
                             + (fmt(distance(statistics.mean(sps), statistics.stdev(sps) / math.sqrt(len(sps)),
                                             res[(k, REFERENCE)]["sp"], res[(k, REFERENCE)]["sp_se"]), "+.2f")
                                if (k, REFERENCE) in res else "n/a")
                             + " (the mean's error from the scatter)")
        L.append("")
    # decision
    L.append("## Decision")
    L.append("")
    verdicts = {}
    for x in xs:
        if x == REFERENCE:
            continue
        why = []
        ok = True
        for k in keys:
            r, ref = res.get((k, x)), res.get((k, REFERENCE))
            if r is None or ref is None:
                why.append(f"{k}: not run, not compared")
                continue
            z = distance(r["sp"], r["sp_se"], ref["sp"], ref["sp_se"])
            if abs(z) > 1.0:
                ok = False
                why.append(f"{k}: s/p z = {z:+.2f}")
        if coll:
            worst = max((p for p in coll[x]["summary"] if p["kind"] in E_DECIDES),
                        key=lambda p: abs(p.get("rel_error", math.inf)))
            if not abs(worst.get("rel_error", math.inf)) <= E_TOL:
                ok = False
                why.append(f"e: {worst['kind']} v = {worst['v']:g} off by {100 * worst['rel_error']:+.2f} % "
                           f"on the mean of {PHASES} phases (range {worst['e_min']:.4f} to {worst['e_max']:.4f})")
        verdicts[x] = (ok, why)
    recommended = REFERENCE
    for x in xs[1:]:
        if not any((k, x) in res for k in keys):
            break
        if verdicts[x][0]:
            recommended = x
        else:
            break
    for x in xs[1:]:
        ok, why = verdicts[x]
        if not any((k, x) in res for k in keys):
            L.append(f"- t_c/{x:g}: not run")
            continue
        L.append(f"- t_c/{x:g}: {'passes' if ok else 'fails'}" + (f" ({'; '.join(why)})" if why else
                 " (every scene's s/p within one combined standard error of t_c/100, every head-on realised e "
                 f"within {100 * E_TOL:g} %)"))
    L.append("")
    L.append(f"Rule: a dt passes when every scene run ({', '.join(keys)}) has its s/p within one combined "
             f"standard error of its t_c/100 run and every head-on realised restitution is within {100 * E_TOL:g} % of e"
             + ("" if coll else " (collisions not measured in this call)") +
             "; the recommendation is the largest dt that passes with every finer dt passing too.")
    L.append("")
    L.append(f"**Recommended: dt = t_c/{recommended:g}.**")
    L.append("")
    L.append("Beside the rule (not part of it): at each X, the s/p distances z of the scenes from their t_c/100 "
             "runs, their mean and the relative differences; one run per scene and dt, so a z of 1 is crossed "
             "by about a third of the comparisons of runs that differ in nothing but noise.")
    L.append("")
    for x in xs[1:]:
        zs = [(k, distance(res[(k, x)]["sp"], res[(k, x)]["sp_se"], res[(k, REFERENCE)]["sp"], res[(k, REFERENCE)]["sp_se"]),
               100 * (res[(k, x)]["sp"] / res[(k, REFERENCE)]["sp"] - 1))
              for k in keys if (k, x) in res and (k, REFERENCE) in res]
        if zs:
            L.append(f"- t_c/{x:g}: z = " + ", ".join(f"{z:+.2f} ({k}, {d:+.1f} %)" for k, z, d in zs)
                     + f"; mean z {sum(z for _, z, _ in zs) / len(zs):+.2f}, largest |z| {max(abs(z) for _, z, _ in zs):.2f}")
    L.append("")
    L.append(f"Run folders: `{args.out}` (not in git); the SS energy terms are cached beside each run folder "
             f"(`<run>.energy.json`), the BB comparisons in `<run>.compare/`.")
    return "\n".join(L)


if __name__ == "__main__":
    main()
