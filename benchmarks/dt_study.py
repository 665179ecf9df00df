"""Time-step study: how coarse may dt = t_c/X be before the DEM answers change?

    python benchmarks/dt_study.py [--out runs/dt-study] [--np 1] [--timesteps 100,50,25,15]
                                  [--scenes bb,ss-mu0.5-i0.5,...] [--quick] [--no-collisions]
                                  [--seeds 1,2 --seeds-at 15,25 [--seed-scenes bb,...]]
                                  [--no-run] [--lock FILE] [--lmp PATH] [--no-page]

Every DEM run goes through the command line, ``shearband dem run ... --timestep X --json --out
OUT``, and is read back from its run folder's ``summary.json`` (the stable contract); the dumps
(the SS energy balance, the collisions) are read by the project's reader, ``dem.dumps``.  A scene already finished in ``--out`` is read back, not run again: the
harness returns a finished folder of the same scene as it is.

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

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import ROOT, parser, write_results_page
from dem import dumps
from dem.ss.frames import iter_frames

REFERENCE = 100.0
E_TOL = 0.005
SCENES = {
    "bb": ["inputs/validate-bb-small.toml"],
    "ss-mu0.5-i0.5": ["--case", "SS", "--I", "0.5", "--mu", "0.5", "--n-spheres", "500", "--target-se", "0.02"],
    "ss-mu0.5-i0.05": ["--case", "SS", "--I", "0.05", "--mu", "0.5", "--n-spheres", "500", "--target-se", "0.02"],
    "ss-mu0-i0.5": ["--case", "SS", "--I", "0.5", "--mu", "0", "--nu-s", "0.636", "--n-spheres", "500",
                    "--target-se", "0.02"],
    "ss-mu0-i0.05": ["--case", "SS", "--I", "0.05", "--mu", "0", "--nu-s", "0.636", "--n-spheres", "500",
                     "--target-se", "0.02"],
}


def scene_args(key: str) -> list[str]:
    """The command-line scene of a key: a scene of SCENES, or ``SCENE@seedN`` (the same with
    ``--seed N``: a replicate; the plain scene's seed derives from its hash, so from X too)."""
    m = re.fullmatch(r"(.+)@seed(\d+)", key)
    return [*SCENES[m.group(1)], "--seed", m.group(2)] if m else SCENES[key]


def cli() -> list[str]:
    """The shearband command line, run by the Python that runs this script, from the checkout
    this script is in (so a worktree runs its own code)."""
    return [sys.executable, "-c", "import sys; from comparison.cli.main import main; sys.exit(main())"]


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def locked(cmd: list[str], lock: str | None) -> list[str]:
    return ["flock", lock, *cmd] if lock else cmd


def fmt(x, spec=".4f"):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def pm(m, s, spec=".4f"):
    if m is None or not math.isfinite(m):
        return "n/a"
    return f"{m:{spec}} ± {s:{spec.lstrip('+')}}" if s is not None and math.isfinite(s) else f"{m:{spec}}"


# --------------------------------------------------------------------------------------------
# runs
# --------------------------------------------------------------------------------------------

def dem_run(key: str, x: float, args) -> dict:
    """Run (or read back) one scene at dt = t_c/x; the summary with ``run_folder`` and the
    wall time of this call."""
    cmd = [*cli(), "dem", "run", *scene_args(key), "--timestep", f"{x:g}", "--np", str(args.np),
           "--json", "--no-progress", "--out", str(args.out)]
    if args.lmp:
        cmd += ["--lmp", args.lmp]
    t0 = time.perf_counter()
    print(f"[{time.strftime('%H:%M:%S')}] {key} at t_c/{x:g} ...", flush=True)
    r = subprocess.run(locked(cmd, args.lock), cwd=ROOT, env=env(), capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{key} at t_c/{x:g} failed (exit {r.returncode}):\n{r.stderr[-3000:]}{r.stdout[-2000:]}")
    summary = None
    for line in r.stdout.splitlines():
        if line.startswith("{"):
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "run_folder" in d:
                summary = d
    if summary is None:
        raise SystemExit(f"{key} at t_c/{x:g}: no JSON summary in the output:\n{r.stdout[-2000:]}")
    folder = Path(summary["run_folder"])
    summary = {**json.loads((folder / "summary.json").read_text()), "run_folder": str(folder)}
    print(f"    {folder.name}: {time.perf_counter() - t0:.1f} s in this call, "
          f"run wall time {summary.get('wall_time_s', math.nan):.1f} s", flush=True)
    return summary


def finished(key: str, x: float, args) -> dict | None:
    """The summary of the scene's finished run folder in --out, or None: the folder's name comes
    from ``shearband dem deck`` (it names folders as ``dem run`` does), nothing is run."""
    with tempfile.TemporaryDirectory() as tmp:
        r = subprocess.run([*cli(), "dem", "deck", *scene_args(key), "--timestep", f"{x:g}", "--out", tmp],
                           cwd=ROOT, env=env(), capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"dem deck failed:\n{r.stderr}")
        name = next(Path(tmp).glob("*/deck.in")).parent.name
    f = args.out / name / "summary.json"
    try:
        s = json.loads(f.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return {**s, "run_folder": str(f.parent)} if s.get("complete") else None


def bb_compare(folder: Path) -> dict:
    """``shearband compare RUN --json`` (into RUN/../<run>.compare, read back when there)."""
    out = folder.parent / (folder.name + ".compare")
    cached = out / "dt-study-compare.json"
    if cached.exists():
        return json.loads(cached.read_text())
    r = subprocess.run([*cli(), "compare", str(folder), "--json", "--out", str(out)], cwd=ROOT, env=env(),
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"compare {folder} failed:\n{r.stderr[-3000:]}")
    data = json.loads(r.stdout[r.stdout.index("{"):])
    out.mkdir(parents=True, exist_ok=True)
    cached.write_text(json.dumps(data))
    return data


def _one_comparison(data: dict) -> dict:
    if "rows" in data:
        return data
    for k in ("comparisons", "runs", "results"):
        if k in data and data[k]:
            v = data[k]
            return v[0] if isinstance(v, list) else next(iter(v.values()))
    raise SystemExit(f"compare --json: no comparison found (keys {sorted(data)})")


def summary_of(key: str, x: float, args) -> dict | None:
    """The summary of the scene ``key`` at dt = t_c/x: run (:func:`dem_run`), or with
    ``--no-run`` read back (:func:`finished`); None, said on stdout, where there is none."""
    s = finished(key, x, args) if args.no_run else dem_run(key, x, args)
    if s is None:
        print(f"{key} at t_c/{x:g}: no finished run in {args.out}", flush=True)
    return s


def _stress_ratio(s: dict) -> dict:
    """A row's s/p of the summary ``s``: mean, standard error, whether it is reliable, n_eff."""
    sp = s["stress_ratio"]
    return {"sp": sp["mean"], "sp_se": sp["se"], "sp_reliable": sp.get("se_reliable"), "sp_neff": sp.get("n_eff")}


def bb_row(s: dict) -> dict:
    c = _one_comparison(bb_compare(Path(s["run_folder"])))
    rows = {r["quantity"]: r for r in c["rows"]}
    en = c.get("energy") or {}
    sqrt_t = rows.get("T^1/2 (core)", {}).get("dem")
    return {
        **_stress_ratio(s),
        "production": f"t = {s['t_production']:.0f}",
        "nu": rows.get("nu (core)", {}).get("dem"), "nu_se": None,
        "T": sqrt_t ** 2 if sqrt_t is not None else None, "T_se": None, "T_what": "T (core), (T^1/2 core mean)^2",
        "gap": s["gap"]["mean"], "gap_se": s["gap"]["se"],
        "closure": en.get("closure"), "closure_se": en.get("closure_se"),
        "closure_what": "(P_in - D)/P_in, compare --json energy" if en.get("closure") is not None
        else f"n/a ({en.get('unavailable', 'no energy block')})",
        "max_overlap": s["regime"]["max_overlap"],
        "particle_steps": (s["n_flow"] + s["n_wall"]) * s["steps"],
        "wall_time_s": s["wall_time_s"], "steps": s["steps"], "stop": s["stop_reason"],
        "t_production": s["t_production"],
    }


# --------------------------------------------------------------------------------------------
# SS energy balance from the dumps
# --------------------------------------------------------------------------------------------

def ss_energy(s: dict) -> dict:
    """Normal-dashpot dissipation per unit volume over the contact frames, against the power
    (s/p) P_yy gamma_dot per unit volume of the summary."""
    import numpy as np

    folder = Path(s["run_folder"])
    cache = folder.parent / (folder.name + ".energy.json")
    if cache.exists():
        return json.loads(cache.read_text())
    cfile, pfile = folder / "contacts.dump", folder / "production.dump"
    if not cfile.exists() or not pfile.exists():
        return {"unavailable": "no contacts.dump or production.dump"}
    kn = float(s["scene"]["dem"].get("stiffness") or 1e4)
    gd = s["shear_rate"]["mean"]
    contact_frames = {c["step"]: c for c in iter_frames(cfile, "local") if len(c["id1"])}
    d_n = []
    for fr in iter_frames(pfile):
        c = contact_frames.get(fr["step"])
        if c is None:
            continue
        ids = fr["id"].astype(int)
        order = np.zeros(ids.max() + 1, dtype=int)
        order[ids] = np.arange(len(ids))
        pos = np.column_stack([fr["x"], fr["y"], fr["z"]])
        vel = np.column_stack([fr["vx"], fr["vy"], fr["vz"]])
        ly, vol = fr["box"]["ly"], fr["box"]["volume"]
        i1 = order[c["id1"].astype(int)]
        i2 = order[c["id2"].astype(int)]
        b = np.column_stack([c["bx"], c["by"], c["bz"]])
        fn = np.column_stack([c["fn_x"], c["fn_y"], c["fn_z"]])
        r = np.linalg.norm(b, axis=1)
        n = b / r[:, None]
        # the image of 2 next to 1 is k boxes up in y: it streams k gamma_dot L_y faster in x
        k = np.rint((pos[i1, 1] - b[:, 1] - pos[i2, 1]) / ly)
        v2 = vel[i2].copy()
        v2[:, 0] += k * gd * ly
        vn = np.einsum("ij,ij->i", vel[i1] - v2, n)
        f_damp = np.einsum("ij,ij->i", fn, n) - kn * (1.0 - r)
        d_n.append(float(-np.sum(f_damp * vn) / vol))
    if not d_n:
        return {"unavailable": "no contact frame matched a production frame"}
    d_n = np.array(d_n)
    power = s["stress_ratio"]["mean"] * s["pressure_measured"]["mean"] * gd
    power_se = power * math.hypot(s["stress_ratio"]["se"] / s["stress_ratio"]["mean"],
                                  s["pressure_measured"]["se"] / s["pressure_measured"]["mean"])
    dn, dn_se = float(d_n.mean()), float(d_n.std(ddof=1) / math.sqrt(len(d_n))) if len(d_n) > 1 else math.nan
    ratio = dn / power
    ratio_se = ratio * math.hypot(dn_se / dn, power_se / power)
    out = {"power": power, "power_se": power_se, "D_n": dn, "D_n_se": dn_se, "frames": len(d_n),
           "D_n_over_power": ratio, "D_n_over_power_se": ratio_se}
    cache.write_text(json.dumps(out))
    return out


def ss_row(s: dict) -> dict:
    en = ss_energy(s)
    frictionless = float(s["scene"].get("mu", 0.0)) == 0.0
    if "unavailable" in en:
        closure, closure_se, what = None, None, f"n/a ({en['unavailable']})"
    elif frictionless:
        closure, closure_se = 1.0 - en["D_n_over_power"], en["D_n_over_power_se"]
        what = f"(P - D_n)/P from the dumps ({en['frames']} contact frames)"
    else:
        closure, closure_se = None, None
        what = (f"D_n/P = {en['D_n_over_power']:.3f} ± {en['D_n_over_power_se']:.3f} "
                f"(tangential part not measurable: no spins in the dump)")
    return {
        **_stress_ratio(s),
        "production": f"strain {s.get('strain_production', math.nan):.1f}",
        "nu_neff": s["volume_fraction"].get("n_eff"),
        "nu_reliable": s["volume_fraction"].get("se_reliable"), "T_reliable": s["temperature"].get("se_reliable"),
        "nu": s["volume_fraction"]["mean"], "nu_se": s["volume_fraction"]["se"],
        "T": s["temperature"]["mean"], "T_se": s["temperature"]["se"], "T_what": "T (summary)",
        "gap": None, "gap_se": None,
        "closure": closure, "closure_se": closure_se, "closure_what": what, "energy": en,
        "max_overlap": s["regime"]["max_overlap"],
        "particle_steps": s["n_spheres"] * s["steps"],
        "wall_time_s": s["wall_time_s"], "steps": s["steps"], "stop": s["stop_reason"],
        "t_production": s["t_production"], "strain_production": s.get("strain_production"),
        "homogeneous": s["regime"].get("homogeneous_simple_shear"),
    }


# --------------------------------------------------------------------------------------------
# binary collisions
# --------------------------------------------------------------------------------------------

def deck_pieces(x: float, args) -> tuple[list[str], list[str], list[str], float]:
    """The parameter variables, contact lines and wall fixes of the default BB deck at t_c/x,
    written by ``shearband dem deck``; and the asked e."""
    with tempfile.TemporaryDirectory() as tmp:
        r = subprocess.run([*cli(), "dem", "deck", *SCENES["bb"], "--timestep", f"{x:g}", "--out", tmp],
                           cwd=ROOT, env=env(), capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"dem deck failed:\n{r.stderr}")
        text = next(Path(tmp).glob("*/deck.in")).read_text()
    lines = text.splitlines()
    units = next(i for i, ln in enumerate(lines) if ln.startswith("units"))
    params = [ln for ln in lines[:units] if ln.startswith("variable")]
    start = next(i for i, ln in enumerate(lines) if ln.startswith("pair_style"))
    stop = next(i for i, ln in enumerate(lines) if ln.startswith("timestep"))
    contact = [ln for ln in lines[start:stop + 1] if not ln.lstrip().startswith("#")]
    fixes = list(dict.fromkeys(ln for ln in lines if re.match(r"fix\s+(integrate|bottom_wall)\s", ln)))
    e = float(re.search(r"^variable e\s+index\s+(\S+)", text, re.M).group(1))
    return params, contact, fixes, e


#: (kind, speed of approach): pairs of atoms ids (a, b); b is the bottom-wall sphere for "wall"
KINDS = ("head-on", "oblique 45°", "wall head-on")
#: the collisions whose realised e decides: head on, where the line of centres stays put.  In an
#: oblique collision it turns during the contact (by about v_t t_c / d), which couples the
#: tangential into the normal velocity: its -v_n'/v_n differs from e by an amount that grows
#: with the speed, at any dt, so it is shown against its own t_c/100 value instead
E_DECIDES = ("head-on", "wall head-on")
SPEEDS = (0.5, 0.1)
#: the smallest surface separation at the start
GAP = 0.002
#: impact phases: the contact begins at a fraction j/PHASES of a step after a step (the starting
#: gaps differ by v dt / PHASES), as the collisions of a flow begin anywhere between two steps
PHASES = 32


def collide(x: float, args, lmp: str) -> dict:
    """Every pair's realised e at t_c/x, and per (kind, v) their mean, smallest and largest."""
    import numpy as np

    params, contact, fixes, e = deck_pieces(x, args)
    import hashlib

    # read back a measurement of the same deck pieces and the same set of collisions in --out
    key = hashlib.sha256(json.dumps([params, contact, fixes, SPEEDS, KINDS, PHASES, GAP]).encode()).hexdigest()[:16]
    cache = args.out / f"collisions-{x:g}-{key}.json"
    if cache.exists():
        return json.loads(cache.read_text())
    # the deck's dt, from the comment of its dt line ("# here 0.00107..."): the phases' gaps
    dt = float(re.search(r"#\s*here\s+(\S+)", next(ln for ln in params if re.match(r"variable dt\s", ln))).group(1))
    atoms, vel, pairs = [], [], []
    cell = 0
    for v in SPEEDS:
        for kind in KINDS:
            for j in range(PHASES):
                cx, cz = 2.0 + 4.0 * (cell % 8), 2.0 + 4.0 * (cell // 8)
                cell += 1
                gap = GAP + j / PHASES * v * dt    # surface separation
                if kind == "head-on":              # along y, closing speed v
                    atoms += [(1, cx, 2.0, cz), (1, cx, 3.0 + gap, cz)]
                    vel += [v / 2, -v / 2]
                    pairs.append((kind, v, j, len(atoms) - 1, len(atoms)))
                elif kind == "oblique 45°":        # centres offset by about sin 45 deg in x
                    s = math.sqrt(0.5)
                    atoms += [(1, cx, 2.0, cz), (1, cx + s, 2.0 + s + gap, cz)]
                    vel += [v / 2, -v / 2]
                    pairs.append((kind, v, j, len(atoms) - 1, len(atoms)))
                else:                              # against a frozen bottom-wall sphere
                    atoms += [(2, cx, 0.0, cz), (1, cx, 1.0 + gap, cz)]
                    vel += [0.0, -v]
                    pairs.append((kind, v, j, len(atoms), len(atoms) - 1))
    n = len(atoms)
    lx, lz = 32.0, 4.0 * (-(-cell // 8))
    t_run = (GAP + 2 * max(SPEEDS) * dt) / min(SPEEDS) + 0.1   # approach, then the longest contact (0.023) and more
    deck = [*params,
            "units lj", "atom_style sphere", "atom_modify map array", "dimension 3", "boundary p f p",
            "comm_modify vel yes", "newton off",
            f"region box block 0 {lx:g} -3 10 0 {lz:g} units box", "create_box 3 box",
            *[f"create_atoms {ty} single {ax!r} {ay!r} {az!r} units box" for ty, ax, ay, az in atoms],
            "set type * diameter 1.0", "set type * density 1.0",
            "group flow type 1", "group bottom type 2", "group top type 3",
            "velocity all set 0.0 0.0 0.0 units box",
            *[f"set atom {i + 1} vy {vel[i]!r}" for i in range(n) if vel[i] != 0.0],
            *contact, *fixes,
            "dump traj all custom 1 traj.dump id x y z vx vy vz",
            "dump_modify traj sort id format float %.15g",
            "thermo 100000",
            f"run $(round({t_run:.3f}/v_dt))",
            'print "DT $(dt:%.17g) TC $(v_t_c:%.17g)"']
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "collide.in").write_text("\n".join(deck) + "\n")
        r = subprocess.run(locked([lmp, "-in", "collide.in", "-log", "none", "-var", "p", "0.0"], args.lock),
                           cwd=tmp, capture_output=True, text=True, timeout=1200)
        if r.returncode != 0:
            raise SystemExit(f"collision deck at t_c/{x:g} failed:\n{r.stdout[-3000:]}")
        frames = [f.rows for f in dumps.frames(Path(tmp, "traj.dump"))]
    a = np.stack(frames)                            # step, atom (sorted by id), id x y z vx vy vz
    m = re.search(r"^DT (\S+) TC (\S+)$", r.stdout, re.M)
    out = {"e": e, "x": x, "dt": float(m.group(1)), "t_c": float(m.group(2)), "pairs": [], "summary": []}
    for kind, v, j, i, k in pairs:
        d = a[:, i - 1, 1:4] - a[:, k - 1, 1:4]
        w = a[:, i - 1, 4:7] - a[:, k - 1, 4:7]
        dist = np.linalg.norm(d, axis=1)
        touch = np.nonzero(dist < 1.0)[0]
        if len(touch) == 0 or touch[0] == 0 or touch[-1] + 1 >= len(a):
            out["pairs"].append({"kind": kind, "v": v, "phase": j, "e_realised": math.nan, "contact_steps": 0})
            continue
        before, after = touch[0] - 1, touch[-1] + 1
        nb, na = d[before] / dist[before], d[after] / dist[after]
        e_r = -float(w[after] @ na) / float(w[before] @ nb)
        out["pairs"].append({"kind": kind, "v": v, "phase": j, "e_realised": e_r, "contact_steps": int(len(touch)),
                             "max_overlap": float(1.0 - dist[touch].min())})
    for v in SPEEDS:
        for kind in KINDS:
            es = np.array([q["e_realised"] for q in out["pairs"] if q["kind"] == kind and q["v"] == v])
            steps = [q["contact_steps"] for q in out["pairs"] if q["kind"] == kind and q["v"] == v]
            out["summary"].append({"kind": kind, "v": v, "e_mean": float(np.mean(es)), "e_min": float(np.min(es)),
                                   "e_max": float(np.max(es)), "rel_error": float(np.mean(es)) / e - 1.0,
                                   "steps_min": int(min(steps)), "steps_max": int(max(steps))})
    args.out.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(out))
    return out


# --------------------------------------------------------------------------------------------
# the tables and the decision
# --------------------------------------------------------------------------------------------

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
        import statistics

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
