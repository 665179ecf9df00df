"""Which statistic of s/p has the smallest honest standard error per unit of production time?

    python benchmarks/estimators.py [--bb-root runs/bb] [--ss-root DIR ...]
                                    [--out /tmp/estimators-cache] [--no-page]

--out is the cache of what the dumps give (one .npz per run; a few seconds per run to make).

Reads finished run folders only (no LAMMPS).  For each BB run the window is the production
between its first and last dump frame; every candidate is computed on it and its standard error
by the estimator of summary.json (``dem.stats.estimate``: the larger of blocking and Geyer's
initial monotone sequence).  ``se*sqrt(T)`` (T the window, in time units) is the error of one
time unit of production: comparable across runs, and its square is the production time needed
for a standard error of 1.  The candidates (all have the same long-run mean):

- ``a``: the harness's statistic, (Fbot_x - Ftop_x) / (2 A p), per walls.dat row;
- ``a_bot``, ``a_top``: one wall alone, Fbot_x / (A p) and -Ftop_x / (A p).  By the momentum
  balance dP_x/dt = -(Fbot_x + Ftop_x) (P_x the flowing spheres' x momentum; checked on the
  dumps below), a_top = a + (dP_x/dt) / (2 A p) and a_bot = a - (dP_x/dt) / (2 A p);
- ``b_virial``: the time integral of the volume average of the shear stress over the gap, from
  the walls and the momentum: a - (dG/dt - y_m dP_x/dt) / (A h p), G = sum m v_x y over the
  flowing spheres, y_m and h the mid-plane and the width of the gap.  The derivative is the
  change between consecutive dump frames over their interval (assigned to the walls.dat rows of
  the interval), so the window's mean is exact: a's mean minus the change of G - y_m P_x over
  the window, divided by A h p T;
- ``b_fit``: a + c1 (dP_x/dt) / (A p) + c2 (dG'/dt) / (A h p), G' = G - y_m P_x, with c1, c2
  the least-squares coefficients of a's means on the two derivatives' means over 16 blocks of
  the window (control variates of known mean zero);
- ``c_layer``, ``c_core``: minus the kinetic plus contact shear stress over the normal stress,
  each averaged over the bins of the gap (``c_layer``: centre planes of the walls widened by
  d/2; ``c_core``: its middle half), per dump frame (``comparison.measure.extract.extract_run``,
  one frame per block), as the ratio of the means (delta method, as SS's s/p);
- ``d_ptop``, ``d_pbot``: a - c (p_top - 1) and a - c (p_bottom - 1) (the mean of both
  pressures is p exactly: the top wall's y momentum and the layer's stay bounded), c fitted
  over 16 blocks;
- ``d_a+c``: (1 - l) a + l c_layer per frame interval (a averaged over the interval), l fitted
  over 16 blocks (both have the mean s/p).

The gap as a control variate has no known mean: estimated from the same window, the
regression estimator is a itself.  It is left out.

Honesty: the window is cut into K consecutive sub-windows at dump frames; the scatter (standard
deviation) of the K sub-window means about their mean is compared with the root mean square of
the standard errors that each sub-window reports for itself (ratio 1: honest; above 1: the
errors are too small).  Per run with K = 4; pooled over the runs as sqrt(sum z^2 / sum (K-1))
with z the deviation of a sub-window's mean from the run's mean of sub-window means over its
own error (K = 4 and 8, a sub-window needing at least 16 samples of the candidate's series).

SS runs (``--ss-root``): the harness's -<P_xy>/<P_yy> (ratio of the means, delta method) against
-<P_xy>/p (p = 1, the height controller holds <P_yy> = p: d ln L_y/dt is proportional to
P_yy - p), -<P_xy>/p with P_yy - p as control variate (coefficient fitted over 16 blocks) and
the mean of the per-row ratio -P_xy/P_yy; the same table, the sub-window check with K = 4 on
runs long enough.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, parser, write_results_page
from dem import stats
from dem.runfolder import RunFolder, read_table

FIT_BLOCKS = 16
K_RUN = 4
K_POOL = (4, 8)
K_EMP = 8
BB_ROOT = ROOT / "runs" / "bb"
SS_ROOTS = (ROOT / "runs" / "ss", ROOT / "runs" / "ssset")
DEFAULT_SCENE = "validate-bb-small (U = 1)"


# ---------------------------------------------------------------------------- the dumps
def dump_series(folder: Path, cache: Path) -> dict:
    """Per production frame: step, the binned sigma_xy and sigma_yy (kinetic plus contact), the
    flowing spheres' x momentum P_x and G = sum m v_x y.  Cached as CACHE/<run>.npz."""
    from comparison.measure.extract import extract_run
    from comparison.measure.profiles import quantities
    from comparison.measure.reader import FastDump

    out = cache / f"{folder.name}.npz"
    if out.exists():
        return dict(np.load(out))
    rf = RunFolder.open(folder)
    prof = extract_run(rf, block_frames=1, reader="numpy")
    q = quantities(prof.sums, prof.edges, prof.area)
    steps = prof.block_steps[:, 1]
    P, G, st = [], [], []
    for fr in FastDump(rf.dump, dt=rf.dt, diameter=1.0, density=1.0):
        if fr.step < steps[0]:
            continue
        f = fr.types == 1
        mv = fr.mass[f] * fr.vel[f, 0]
        P.append(float(mv.sum()))
        G.append(float(np.sum(mv * fr.pos[f, 1])))
        st.append(fr.step)
    if not np.array_equal(np.array(st), steps):
        raise RuntimeError(f"{folder}: the dump's frames and the extraction's blocks differ")
    d = {"step": steps, "edges": prof.edges, "sxy": q["sigma_xy"], "syy": q["sigma_yy"],
         "Px": np.array(P), "G": np.array(G)}
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(out, **d)
    return d


# ---------------------------------------------------------------------------- statistics
def ratio_series(num, den):
    """mean(num)/mean(den) and the linearised series whose mean and error are the ratio's."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    r = float(num.mean() / den.mean())
    return r + (num - r * den) / den.mean()


def fit(y, controls, n_blocks=FIT_BLOCKS):
    """Least-squares coefficients of y's block means on the controls' block means (each
    control of known mean zero), so that y - sum c_j x_j has the smallest variance."""
    n = len(y) // n_blocks * n_blocks
    yb = np.asarray(y[:n]).reshape(n_blocks, -1).mean(1)
    X = np.column_stack([np.asarray(x[:n]).reshape(n_blocks, -1).mean(1) for x in controls])
    X = X - X.mean(0)
    c, *_ = np.linalg.lstsq(X, yb - yb.mean(), rcond=None)
    return c


def honesty(x, bounds, k, estimator=None):
    """Cut x at the given sample indices (k + 1 of them) into k sub-windows: (z values, the
    scatter of their means over the rms of their own errors), or None if a piece is too short."""
    pieces = [x[bounds[i]:bounds[i + 1]] for i in range(k)]
    if min(len(p) for p in pieces) < stats.MIN_BLOCKS:
        return None
    est = [(estimator or stats.estimate)(p) for p in pieces]
    means = np.array([e.mean for e in est])
    se = np.array([e.se for e in est])
    z = (means - means.mean()) / se
    return z, float(means.std(ddof=1) / math.sqrt(np.mean(se ** 2))), means


# ---------------------------------------------------------------------------- BB
def bb_candidates(folder: Path, cache: Path) -> dict:
    rf = RunFolder.open(folder)
    s = rf.summary
    A, p = float(s["wall_area"]), 1.0
    dt = float(s["dt"])
    w = rf.table("walls.dat")
    d = dump_series(folder, cache)
    fs = d["step"]
    m = (w["step"] > fs[0]) & (w["step"] <= fs[-1])
    step = w["step"][m]
    row_steps = float(np.median(np.diff(step)))
    k_of_row = np.searchsorted(fs, step, side="left") - 1          # frame interval of each row
    n_int = len(fs) - 1
    if np.bincount(k_of_row, minlength=n_int).min() == 0:
        raise RuntimeError(f"{folder}: a frame interval without walls.dat rows")
    T = (fs[-1] - fs[0]) * dt
    fbx, ftx = w["Fbot_x"][m], w["Ftop_x"][m]
    a = (fbx - ftx) / (2 * A * p)
    yb, yt = w["y_wall_bottom"][m], w["y_wall_top"][m]
    h, ym = float(np.mean(yt - yb)), float(np.mean(0.5 * (yt + yb)))
    # momentum balance check: rows' integral of Fbot_x + Ftop_x between frames against -dP_x
    fsum = np.bincount(k_of_row, weights=(fbx + ftx) * row_steps * dt, minlength=n_int)
    dP = np.diff(d["Px"])
    balance = {"rms_dP": float(dP.std()), "rms_residual": float((fsum + dP).std())}
    dti = np.diff(fs) * dt                                           # interval lengths
    Pdot = (dP / dti)[k_of_row]                                      # per row
    Gp = d["G"] - ym * d["Px"]
    Gdot = (np.diff(Gp) / dti)[k_of_row]
    rows = {"a": a, "a_bot": fbx / (A * p), "a_top": -ftx / (A * p),
            "b_virial": a - Gdot / (A * h * p)}
    ctrl_b = [Pdot / (A * p), Gdot / (A * h * p)]
    cb = fit(a, ctrl_b)
    rows["b_fit"] = a - cb[0] * ctrl_b[0] - cb[1] * ctrl_b[1]
    pt, pb = w["Ftop_y"][m] / (A * p) - 1.0, -w["Fbot_y"][m] / (A * p) - 1.0
    c_pt, c_pb = fit(a, [pt])[0], fit(a, [pb])[0]
    rows["d_ptop"] = a - c_pt * pt
    rows["d_pbot"] = a - c_pb * pb
    coef = {"b_fit": f"c1 = {cb[0]:.3f}, c2 = {cb[1]:.3f}", "d_ptop": f"c = {c_pt:.3f}",
            "d_pbot": f"c = {c_pb:.3f}"}
    # snapshot volume averages, per frame
    e = d["edges"]
    yc = 0.5 * (e[1:] + e[:-1])
    frames = {}
    for name, lo, hi in (("c_layer", yb.mean() - 0.5, yt.mean() + 0.5),
                         ("c_core", ym - h / 4, ym + h / 4)):
        sel = (yc > lo) & (yc < hi)
        frames[name] = ratio_series(-np.nansum(d["sxy"][:, sel], 1), np.nansum(d["syy"][:, sel], 1))
    # a per frame interval against c_layer at the interval's end frame
    a_int = np.bincount(k_of_row, weights=a, minlength=n_int) / np.bincount(k_of_row, minlength=n_int)
    c_end = frames["c_layer"][1:]
    lam = fit(a_int, [c_end - a_int])[0]
    # the frame-level series start with the first frame, the interval series with the first interval
    frames_int = {"d_a+c": a_int + lam * (c_end - a_int)}
    coef["d_a+c"] = f"l = {lam:.3f}"
    return {"folder": folder, "name": folder.name, "scene": rf.scene, "T": T, "rows": rows,
            "k_of_row": k_of_row, "frames": frames, "frames_int": frames_int, "a_int": a_int,
            "coef": coef, "balance": balance, "summary": s}


ORDER = ("a", "a_bot", "a_top", "b_virial", "b_fit", "c_layer", "c_core", "d_ptop", "d_pbot", "d_a+c")


def bb_table(r: dict, pooled: dict) -> tuple[list[str], dict]:
    """The rows of one run's table, and per candidate its numbers."""
    T = r["T"]
    n_int = len(r["a_int"])
    out = {}
    kor = r["k_of_row"]
    a_rows = r["rows"]["a"]
    for name in ORDER:
        if name in r["rows"]:
            x = r["rows"][name]
            idx = lambda k: np.searchsorted(kor, k, side="left")              # noqa: E731
            diff = x - a_rows
        elif name in r["frames"]:
            x = r["frames"][name]
            idx = lambda k: k                                                 # noqa: E731 (frames 0..n_int)
            diff = x[1:] - r["a_int"]
        else:
            x = r["frames_int"][name]
            idx = lambda k: k                                                 # noqa: E731
            diff = x - r["a_int"]
        e = stats.estimate(x)
        ed = stats.estimate(diff)
        hon = {}
        for K in sorted(set(K_POOL) | {K_RUN}):
            cut = [idx(int(round(i * n_int / K))) for i in range(K)] + [len(x)]
            res = honesty(x, cut, K)
            hon[K] = res
            if res is not None and K in K_POOL:
                pooled.setdefault((name, K), []).extend(res[0].tolist())
        # the window's own sub-window means (K_EMP of them, no minimum length): the empirical
        # variance of a mean over T / K_EMP, paired with a's on the same sub-windows
        cut = [idx(int(round(i * n_int / K_EMP))) for i in range(K_EMP)] + [len(x)]
        sub = np.array([x[cut[i]:cut[i + 1]].mean() for i in range(K_EMP)])
        out[name] = {"sub": sub, "mean": e.mean, "se": e.se, "se_T": e.se * math.sqrt(T), "n": e.n, "n_eff": e.n_eff,
                     "reliable": e.reliable, "z_vs_a": (ed.mean / ed.se) if ed.se > 0 else 0.0,
                     "honesty": hon[K_RUN][1] if hon[K_RUN] is not None else math.nan}
    base = out["a"]["se_T"]
    va = np.var(out["a"]["sub"], ddof=1)
    lines = ["| statistic | samples | mean | se | se*sqrt(T) | ratio to a | variance ratio | (x - a)/se | honesty (K = 4) "
             f"| empirical variance ratio (K = {K_EMP}) | fitted |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for name in ORDER:
        o = out[name]
        o["ratio"] = o["se_T"] / base
        o["emp"] = float(np.var(o["sub"], ddof=1) / va)
        lines.append(f"| {name} | {o['n']} | {o['mean']:.4f} | {o['se']:.5f}{'' if o['reliable'] else ' (≥)'} | "
                     f"{o['se_T']:.4f} | {o['ratio']:.3f} | {o['ratio'] ** 2:.3f} | {o['z_vs_a']:+.2f} | "
                     f"{o['honesty']:.2f} | {o['emp']:.3f} | {r['coef'].get(name, '')} |")
    return lines, out


# ---------------------------------------------------------------------------- SS
def ss_candidates(folder: Path) -> dict | None:
    from dem.ss import deck as ssdeck
    sp = folder / "summary.json"
    if not sp.exists():
        return None
    import json
    summ = json.loads(sp.read_text())
    if not summ.get("complete"):
        return None
    st = json.loads((folder / "state.json").read_text())
    a = read_table(folder / "ss.dat", ssdeck.SS_COLUMNS)
    ss = {c: a[:, k] for k, c in enumerate(ssdeck.SS_COLUMNS)}
    m = ss["time"] > st["t_prod_begin"] + 1e-9
    pxy, pyy = ss["Pxy"][m], ss["Pyy"][m]
    t = ss["time"][m]
    T = float(t[-1] - t[0] + np.median(np.diff(t)))
    p = 1.0
    c = fit(-pxy / p, [pyy / p - 1.0])[0]
    series = {"ratio (harness)": ratio_series(-pxy, pyy), "-Pxy/p": -pxy / p,
              "-Pxy/p, CV P_yy": -pxy / p - c * (pyy / p - 1.0), "mean of -Pxy/Pyy": -pxy / pyy}
    return {"name": folder.name, "T": T, "series": series, "c": c, "I": summ.get("scene", {}).get("I"),
            "mu": summ.get("scene", {}).get("mu"), "pyy": stats.estimate(pyy)}


def ss_report(folders) -> tuple[list[str], dict]:
    lines = ["| run | mu | I | T | statistic | mean | se | se*sqrt(T) | ratio to harness | (x - harness)/se | honesty (K = 4) |",
             "| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    pooled = {}
    for f in folders:
        r = ss_candidates(f)
        if r is None:
            continue
        base = None
        h0 = r["series"]["ratio (harness)"]
        for name, x in r["series"].items():
            e = stats.estimate(x)
            ed = stats.estimate(x - h0)
            n = len(x)
            res = honesty(x, [int(round(i * n / K_RUN)) for i in range(K_RUN)] + [n], K_RUN)
            if res is not None:
                pooled.setdefault(name, []).extend(res[0].tolist())
            seT = e.se * math.sqrt(r["T"])
            base = seT if base is None else base
            z = ed.mean / ed.se if ed.se > 0 else 0.0
            lines.append(f"| {r['name']} | {r['mu']} | {r['I']} | {r['T']:.0f} | {name} | {e.mean:.4f} | {e.se:.5f}"
                         f"{'' if e.reliable else ' (≥)'} | {seT:.4f} | {seT / base:.3f} | {z:+.2f} | "
                         f"{res[1] if res else math.nan:.2f} |")
    return lines, pooled


# ---------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = parser(__doc__, "/tmp/estimators-cache", brief=True, page=True)
    ap.add_argument("--bb-root", default=str(BB_ROOT))
    ap.add_argument("--ss-root", nargs="*", default=[str(r) for r in SS_ROOTS])
    args = ap.parse_args(argv)
    body = []

    def say(text=""):
        print(text)
        body.append(text)

    runs = sorted(p for p in Path(args.bb_root).iterdir() if (p / "summary.json").exists())
    pooled, per_run = {}, {}
    say("## BB: plane shear between bumpy walls\n")
    say("Window: the production between the first and the last dump frame. se: `dem.stats.estimate` of the "
        "candidate's series ((≥): not flagged reliable). se*sqrt(T): the error of one time unit of production. "
        "ratio to a: se*sqrt(T) over that of the harness's a; variance ratio: its square, the factor on the "
        "production time for the same error. (x - a)/se: the mean difference from a over the standard error "
        "of the paired difference series. honesty: scatter of K = 4 sub-window means over the rms of their "
        "reported errors.\n")
    for f in runs:
        r = bb_candidates(f, args.out)
        sc = r["scene"]
        say(f"### {r['name']}\n")
        say(f"H = {sc.H:g}, U = {sc.U:g}, mu = {sc.mu:g}, wall area {r['summary']['wall_area']:.0f}; window "
            f"T = {r['T']:.1f} ({len(r['a_int']) + 1} frames, {len(r['rows']['a'])} walls.dat rows); momentum "
            f"balance between frames: rms change of P_x {r['balance']['rms_dP']:.3g}, rms of "
            f"(integral of Fbot_x + Ftop_x) + change of P_x {r['balance']['rms_residual']:.3g}.\n")
        lines, out = bb_table(r, pooled)
        for line in lines:
            say(line)
        say()
        per_run[r["name"]] = (r, out)

    say("### Pooled over the BB runs\n")
    say("Honesty pooled: sqrt(sum z^2 / sum (K - 1)) over the runs whose sub-windows hold at least 16 samples; "
        "its own relative error is about 1/sqrt(2 sum (K - 1)). Geometric mean of the variance ratio to a over "
        "the runs.\n")
    say("| statistic | honesty K = 4 (dof) | honesty K = 8 (dof) | reported variance ratio to a: geometric mean | min | max "
        f"| empirical variance ratio (K = {K_EMP}): geometric mean | pooled | min | max |")
    say("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    nruns = {K: 0 for K in K_POOL}
    summary_rows = {}
    for name in ORDER:
        cells = []
        for K in K_POOL:
            z = np.array(pooled.get((name, K), []))
            dof = len(z) * (K - 1) / K
            cells.append(f"{math.sqrt(np.sum(z ** 2) / dof):.2f} ({dof:.0f})" if len(z) else "–")
        vr = np.array([out[name]["ratio"] ** 2 for _, out in per_run.values()])
        gm = float(np.exp(np.mean(np.log(vr))))
        ev = np.array([out[name]["emp"] for _, out in per_run.values()])
        # pooled: the sub-window deviations of every run in units of a's, summed
        pool = sum(np.sum((o[name]["sub"] - o[name]["sub"].mean()) ** 2) / np.var(o["a"]["sub"], ddof=1)
                   for _, o in per_run.values()) / (len(per_run) * (K_EMP - 1))
        egm = float(np.exp(np.mean(np.log(ev))))
        summary_rows[name] = (gm, float(vr.min()), float(vr.max()), egm, pool)
        say(f"| {name} | {cells[0]} | {cells[1]} | {gm:.3f} | {vr.min():.3f} | {vr.max():.3f} | {egm:.3f} | {pool:.3f} | "
            f"{ev.min():.3f} | {ev.max():.3f} |")
    del nruns
    say()
    # the harness's a with blocking alone as its error (the max over blocking levels, no Geyer)
    cells = []
    for K in K_POOL:
        z = []
        for r, _ in per_run.values():
            kor, n_int = r["k_of_row"], len(r["a_int"])
            cut = [int(np.searchsorted(kor, int(round(i * n_int / K)))) for i in range(K)] + [len(kor)]
            res = honesty(r["rows"]["a"], cut, K, stats.blocked_se)
            if res is not None:
                z += res[0].tolist()
        z = np.array(z)
        dof = len(z) * (K - 1) / K
        cells.append(f"{math.sqrt(np.sum(z ** 2) / dof):.2f} ({dof:.0f})")
    say(f"The same check of a with blocking alone as its error (`dem.stats.blocked_se`): honesty {cells[0]} at K = 4, "
        f"{cells[1]} at K = 8.\n")

    best = min((n for n in ORDER if n != "a"), key=lambda n: summary_rows[n][3])
    dflt = next((o for n, (r, o) in per_run.items() if r["scene"].name == "validate-bb-small" and r["scene"].U == 1.0),
                None)
    say("### Reading\n")
    say(f"- Smallest empirical variance of sub-window means (geometric mean over the runs, K = {K_EMP}): **{best}**, "
        f"{summary_rows[best][3]:.3f} of a's (pooled {summary_rows[best][4]:.3f}; reported-se variance ratio "
        f"{summary_rows[best][0]:.3f}). A variance ratio of 0.9 is 10 % less production time for the same error; the "
        f"ratios of {K_EMP} sub-windows carry about 7 degrees of freedom per run each.")
    if dflt is not None:
        say(f"- On the default scene ({DEFAULT_SCENE}): {best} has reported variance ratio {dflt[best]['ratio'] ** 2:.3f} "
            f"and empirical {dflt[best]['emp']:.3f}; a's own honesty there (K = 4) {dflt['a']['honesty']:.2f}.")
    say("- b_fit's two coefficients are fitted on the window it is judged on (in-sample: its empirical ratio is "
        "optimistic, and its fitted coefficients change from run to run); b_virial has none: "
        f"{summary_rows['b_virial'][3]:.3f} (pooled {summary_rows['b_virial'][4]:.3f}).")
    say("- a, b_virial, d_ptop and d_pbot differ from each other in mean by a few 1e-4 (the controls are time "
        "derivatives of bounded quantities: their window means are a boundary term over T); a lower reported error "
        "among them is a different error estimate of almost the same number, not a smaller variance. The sub-window "
        "scatter (the empirical column) is what decides.")
    say("- a_top and a_bot contain -/+ (change of P_x) / (2 A p T): the layer's x momentum wanders over tens of time "
        "units, so one wall alone scatters more than the mean of the two, whatever its reported error says.")
    say("- c_layer and c_core are dump snapshots (one frame each 1.94 time units): the instantaneous stress between "
        "frames is not seen, so except in the thickest layer they scatter more than the walls' continuous record.")
    say()

    ss_folders = []
    for root in args.ss_root:
        if Path(root).is_dir():
            ss_folders += sorted(p for p in Path(root).iterdir() if p.is_dir())
    if ss_folders:
        say("## SS: homogeneous simple shear\n")
        say("The harness's -<P_xy>/<P_yy> (delta method) against the alternatives on the same production rows "
            "of ss.dat; ratio to harness: of se*sqrt(T). Honesty only for runs whose K = 4 sub-windows hold 16 "
            "rows or more.\n")
        lines, ss_pooled = ss_report(ss_folders)
        for line in lines:
            say(line)
        say()
        say("| statistic | pooled honesty K = 4 (dof) |")
        say("| --- | ---: |")
        for name, z in ss_pooled.items():
            z = np.array(z)
            dof = len(z) * (K_RUN - 1) / K_RUN
            say(f"| {name} | {math.sqrt(np.sum(z ** 2) / dof):.2f} ({dof:.0f}) |")
        say()

    if not args.no_page:
        print("wrote", write_results_page("estimators", "Estimators of s/p: standard error per unit of production time",
                                          "\n".join(body)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
