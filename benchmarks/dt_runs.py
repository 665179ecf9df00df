"""The measurements of the time-step study (``benchmarks/dt_study.py``, whose docstring says what
they are): its DEM runs through the command line, read back, and the rows of its table; the SS
energy balance from the dumps; the binary collisions at each dt."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT
from dem import dumps
from dem.ss.frames import iter_frames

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
    """The shearband command line, run by the Python that runs the study, from the checkout
    these benchmarks are in (so a worktree runs its own code)."""
    return [sys.executable, "-c", "import sys; from comparison.cli.main import main; sys.exit(main())"]


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def locked(cmd: list[str], lock: str | None) -> list[str]:
    return ["flock", lock, *cmd] if lock else cmd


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
    params, contact, fixes, e = deck_pieces(x, args)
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
