"""Run an SS deck (homogeneous simple shear) under the harness: steady state, stop, summary.

The same handshake as BB (:mod:`dem.runner`): at the end of every segment the deck waits for
``control.in`` stamped with that segment's step, and the harness decides from the ss.dat and
diag.dat rows up to that step only, so a run is deterministic whatever the timing.  Shear
ends when two consecutive windows of WINDOW_STRAIN strain agree in s/p and nu (dem.stats) and
the mean P_yy over them is p within their error (the height controller has settled);
production stops when the standard error of s/p is at most target_se of it (after at least
MIN_PROD_WINDOWS windows and MIN_PROD_ROWS rows), or at max_strain / max_time.  A folder with
restart files is resumed from its last complete one; summary.json is written last.

s/p is the ratio of the means, -<P_xy>/<P_yy>; its standard error is that of the mean of the
linearised series (-P_xy - R P_yy)/<P_yy> (delta method), by :func:`dem.stats.estimate`.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import signal
import sys
import time
from pathlib import Path

import numpy as np

from theory.errors import ParameterError
from theory.fileio import atomic_write
from theory.scene import Scene

from . import order, process, ss_analysis, stats
from . import ss_deck as deckmod
from .errors import LammpsError, RunFolderError
from .control import phase_at as _phase_at
from .control import write_control as _write_control
from .process import ScreenReader as _Output
from .process import on_sigterm as _on_sigterm
from .process import alive as _alive
from .process import descendants, find_executable, lammps_version, launch_command
from .process import stop as _kill
from .runfolder import CONTROL, STATE, SUMMARY, RunFolder, read_phases, read_table, rotate_log, run_clock
from .runfolder import TableTail as _Tail
from .runfolder import read_state as _read_state
from .runfolder import truncate_dump as _truncate_dump
from .runfolder import truncate_phases as _truncate_phases
from .runfolder import truncate_table as _truncate_table
from .runfolder import write_state as _write_state

_prune_restarts = RunFolder.prune_restarts

log = logging.getLogger(__name__)

#: Steady-state windows, in strain (and at least T_WINDOW_MIN time units).
WINDOW_STRAIN = 0.5
T_WINDOW_MIN = 2.0
#: Longest shear phase before production starts anyway, in strain.
S_SHEAR_MAX = 10.0
MIN_PROD_WINDOWS = 2
MIN_PROD_ROWS = 128
OVERLAP_LIMIT = 0.01
OUTPUTS = ("ss.dat", "diag.dat", "press.dat")
DUMPS = ("production.dump", "contacts.dump")


def window(p: deckmod.SSPlan) -> float:
    return max(T_WINDOW_MIN, WINDOW_STRAIN / p.gamma_dot)


def series(folder: Path) -> dict:
    """The ss.dat rows as arrays, with s/p per row."""
    a = read_table(folder / "ss.dat", deckmod.SS_COLUMNS)
    d = {c: a[:, k] for k, c in enumerate(deckmod.SS_COLUMNS)}
    return d


def ratio_estimate(num, den) -> dict:
    """mean(num)/mean(den) with the standard error of the linearised series (delta method)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    if len(num) == 0:
        return stats.Estimate(math.nan, math.nan, 0, 0).as_dict()
    r = float(num.mean() / den.mean())
    est = stats.estimate(r + (num - r * den) / den.mean())
    return {**est.as_dict(), "mean": r, "definition": "ratio of the means; error by the delta method"}


def _nu_at(folder: Path, steps) -> np.ndarray:
    d = read_table(folder / "diag.dat", deckmod.DIAG_COLUMNS)
    if not len(d):
        return np.full(len(steps), math.nan)
    idx = {int(s): k for k, s in enumerate(d[:, 0])}
    return np.array([d[idx[int(s)], 3] if int(s) in idx else math.nan for s in steps])


def _decide(ss: dict, nu: np.ndarray, step: int, phase: str, first: dict, win: float, p, steady: int, stop: int,
            scan_from):
    m = ss["step"] <= step
    t = ss["time"][m]
    out = {"steady": steady, "stop": stop, "t_steady_window": None, "t_now": float(t[-1]) if len(t) else math.nan,
           "sp": math.nan, "se": math.nan, "scan_from": scan_from}
    if phase == "shear" and not steady and "shear" in first and len(t):
        sp = -ss["Pxy"][m] / ss["Pyy"][m]
        nm, pyy = nu[m], ss["Pyy"][m]
        ok = np.isfinite(nm)
        start, out["scan_from"] = stats.steady_scan(t[ok], [sp[ok], nm[ok]], win, first["shear"][1], scan_from)
        if start is not None and _pressure_settled(t, pyy, start, win):
            out["steady"], out["t_steady_window"] = 1, start
        elif start is not None:  # the windows agree but the box still moves: look further on
            out["scan_from"] = start + win / 2
    if phase == "prod" and "prod" in first and len(t):
        t0 = first["prod"][1]
        mp = t > t0 + 1e-9
        est = ratio_estimate(-ss["Pxy"][m][mp], ss["Pyy"][m][mp])
        out["sp"], out["se"] = est["mean"], est["se"]
        dur = out["t_now"] - t0
        if (not stop and est["n_samples"] >= MIN_PROD_ROWS and dur >= MIN_PROD_WINDOWS * win
                and math.isfinite(est["se"]) and est["se"] <= p.dem.target_se * abs(est["mean"])):
            out["stop"] = 1
    return out


def _pressure_settled(t, pyy, start: float, win: float) -> bool:
    """Whether the mean P_yy over the two windows from `start` is p = 1 within STEADY_SIGMAS
    standard errors: the integral controller has done its work (while the box still compacts
    or dilates, <P_yy> stays off p by the drift of ln L_y over GAIN strains, and s/p and nu may
    agree between two windows within their noise all the same)."""
    m = (t > start) & (t <= start + 2 * win)
    est = stats.estimate(pyy[m])
    return bool(math.isfinite(est.se) and abs(est.mean - 1.0) <= stats.STEADY_SIGMAS * est.se)


def _reset(folder: Path) -> None:
    for name in OUTPUTS + DUMPS + ("log.lammps", "phases.txt", SUMMARY, STATE, CONTROL):
        (folder / name).unlink(missing_ok=True)
    for f in folder.glob("log.part*.lammps"):
        f.unlink()
    shutil.rmtree(folder / "restart", ignore_errors=True)


def run(scene: Scene, out_dir, np: int = 1, launcher=None, progress: bool = True, exact: bool = False,
        echo: bool = False, poll: float = 1.0) -> dict:
    """Run (or resume, or read back) the DEM of an SS scene; return the summary dict."""
    if not isinstance(np, int) or isinstance(np, bool) or np < 1:
        raise ParameterError("np", np, "must be a positive integer (MPI ranks)")
    p = deckmod.plan(scene)
    folder = deckmod.resolve_folder(scene, out_dir, exact)
    rf = RunFolder(folder)
    if rf.complete:
        if not deckmod.is_current(folder, p):
            log.warning("%s: made by an earlier version of the SS deck; its results are reused as they are", folder)
        return rf.summary
    restarts = rf.restarts() if (folder / "deck.in").exists() and deckmod.is_current(folder, p) else []
    state = _read_state(folder)
    if _alive(state.get("lammps_pids")):
        raise RunFolderError(str(folder), f"LAMMPS is still running there (processes {state['lammps_pids']})")
    if restarts and state.get("scene_hash") == scene.hash:
        step, phase, rfile = restarts[-1]
        resume = {"resume": "1", "resume_file": str(rfile.relative_to(folder)), "resume_phase": phase}
        _truncate_phases(folder / "phases.txt", step)
        marks = {ev: (st, tt) for ev, st, tt in reversed(read_phases(folder / "phases.txt"))}
        if phase == "prod":
            resume["t_prod_start"] = repr(marks["prod"][1])
        for name in OUTPUTS:
            _truncate_table(folder / name, step)
        for name in DUMPS:
            _truncate_dump(folder / name, step)
        rotate_log(folder)
        log.info("resuming %s from step %d (%s)", folder, step, phase)
    else:
        if folder.exists():
            _reset(folder)
        deckmod.write_deck(scene, folder, exact=True, plan_=p)
        state, resume, step = {"scene_hash": scene.hash, "wall_time_s": 0.0}, {}, 0
    state.setdefault("wall_time_s", 0.0)
    state["resumed"] = state.get("resumed", 0) + (1 if resume else 0)
    _write_state(folder, state)

    steady_flag = 1 if resume.get("resume_phase") == "prod" else 0
    stop_flag = 0
    decided = step
    _write_control(folder, steady_flag, stop_flag, -1)
    cmd = launch_command(np, launcher) + [find_executable("lmp"), "-in", "deck.in", "-log", "log.lammps",
                                          "-var", "control", "1", "-var", "s_shear", repr(S_SHEAR_MAX)]
    for k, v in resume.items():
        cmd += ["-var", k, v]
    win = window(p)
    bar = _bar(progress, p)
    clock = run_clock(state)  # the time so far, in state.json at every boundary
    proc = process.start(cmd, folder)
    state["lammps_pids"] = [proc.pid]
    _write_state(folder, state)
    out = _Output(proc.stdout, sys.stdout if echo else None)
    phase = resume.get("resume_phase", "prep")
    tail = _Tail(folder / "ss.dat", deckmod.SS_COLUMNS)
    n_rows, scan_from, t_pids = 0, None, time.monotonic()
    last = {"sp": math.nan, "se": math.nan}
    old_term = _on_sigterm()  # SIGTERM ends the harness as Ctrl-C does: LAMMPS stopped, the state kept
    try:
        while True:
            a = tail.update()
            fresh = a[n_rows:, 0]
            n_rows = len(a)
            bounds = [int(s) for s in fresh if int(s) % p.n_seg == 0 and int(s) > decided]
            if bounds:
                ss = {c: a[:, k] for k, c in enumerate(deckmod.SS_COLUMNS)}
                nu = _nu_at(folder, ss["step"])
                marks = read_phases(folder / "phases.txt")
                first: dict = {}
                for ev, st, tt in marks:
                    first.setdefault(ev, (st, tt))
                for S in bounds:
                    phase = _phase_at(marks, S, phase)
                    d = _decide(ss, nu, S, phase, first, win, p, steady_flag, stop_flag, scan_from)
                    scan_from = d["scan_from"]
                    if d["steady"] and not steady_flag:
                        state.update(steady_detected=True, t_steady_window=d["t_steady_window"], steady_decided_step=S)
                    if d["stop"] and not stop_flag:
                        state.update(stop_requested_at=d["t_now"], stop_decided_step=S)
                    steady_flag, stop_flag = d["steady"], d["stop"]
                    if math.isfinite(d["sp"]):
                        last = {"sp": d["sp"], "se": d["se"]}
                    _write_control(folder, steady_flag, stop_flag, S)
                    decided = S
                if "prod" in first:
                    state["step_prod_begin"], state["t_prod_begin"] = first["prod"]
                if "shear" in first:
                    state["t_shear_begin"] = first["shear"][1]
                clock()
                _write_state(folder, state)
                _prune_restarts(rf)
                _draw(bar, phase, float(ss["time"][-1]), last, p)
            if out.eof:
                break
            if time.monotonic() - t_pids > 5.0:
                t_pids = time.monotonic()
                state["lammps_pids"] = [proc.pid] + descendants(proc.pid)
            out.wait(poll)
        proc.wait()
    except BaseException:
        _kill(proc, state.get("lammps_pids", []))
        clock()  # keep the time spent so far: a resumed run adds to it
        _write_state(folder, state)
        raise
    finally:
        out.close()
        if bar is not None:
            bar.close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    state.pop("lammps_pids", None)
    clock()
    _write_state(folder, state)
    done, text = process.finished(folder, out)
    if proc.returncode != 0 or not done:
        raise LammpsError(proc.returncode, text, cmd, str(folder))
    _prune_restarts(rf)
    summary = summarise(folder, scene, p, state)
    atomic_write(folder / SUMMARY, json.dumps(summary, indent=2, allow_nan=True) + "\n")
    return summary


def _bar(enabled: bool, p):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    total = S_SHEAR_MAX + p.max_time * p.gamma_dot
    return tqdm(total=round(total, 2), unit="strain", file=sys.stderr, dynamic_ncols=True,
                bar_format="{desc} |{bar}| strain {n:.2f} [{elapsed}] {postfix}")


def _draw(bar, phase, t_now, last, p):
    if bar is None:
        return
    try:
        bar.n = round(max(0.0, (t_now - p.t_prep) * p.gamma_dot), 2)
        bar.total = max(bar.total, bar.n + 0.01)
        bar.set_description_str(phase)
        if math.isfinite(last["sp"]):
            bar.set_postfix_str(f"s/p={last['sp']:.4f}±{last['se']:.4f}")
        bar.refresh()
    except Exception:  # noqa: BLE001 - the bar is cosmetic
        pass


# ---------------------------------------------------------------------------- summary
def summarise(folder: Path, scene: Scene, p: deckmod.SSPlan, state: dict) -> dict:
    from theory import __version__

    folder = Path(folder)
    ss = series(folder)
    t0 = state["t_prod_begin"]
    m = ss["time"] > t0 + 1e-9
    diag = read_table(folder / "diag.dat", deckmod.DIAG_COLUMNS)
    dm = diag[:, 1] > t0 + 1e-9 if len(diag) else np.zeros(0, bool)
    pxy, pyy = ss["Pxy"][m], ss["Pyy"][m]
    sp = ratio_estimate(-pxy, pyy)
    # compute pressure's kinetic P_xx includes the box's uniform drift in x: nu drift^2 off
    pxx = ss["Pxx"][m] - _nu_at(folder, ss["step"][m]) * ss["drift_x"][m] ** 2
    p_mean = stats.estimate((pxx + pyy + ss["Pzz"][m]) / 3.0)
    pyy_est = stats.estimate(pyy)
    # I = gamma_dot d (rho/P_yy)^(1/2), by the delta method about the mean P_yy
    i_meas = p.gamma_dot / math.sqrt(pyy_est.mean)
    i_est = stats.estimate(i_meas * (1.0 - 0.5 * (pyy - pyy_est.mean) / pyy_est.mean))
    nu = stats.estimate(diag[dm, 3])
    temp = stats.estimate(ss["T"][m])
    a = ss_analysis.analyse(folder, p.gamma_dot, ss_analysis.frames_per_block(p.n_dump, p.dt, p.gamma_dot))
    if a["n_spheres"] != p.n:
        raise RunFolderError(str(folder), f"production.dump holds {a['n_spheres']} spheres, the deck asked for {p.n} "
                             "(insertion incomplete?)")
    slope = stats.estimate(a["profile_slopes"])
    max_overlap = float(diag[dm, 5].max()) if dm.any() else math.nan
    t_end = float(ss["time"][-1])
    stop_reason = ("target_se" if math.isfinite(sp["se"]) and sp["se"] <= p.dem.target_se * abs(sp["mean"])
                   else "max_strain")
    band = a["banding"]
    regime = {
        "max_overlap": max_overlap, "overlap_limit": OVERLAP_LIMIT, "overlap_ok": bool(max_overlap <= OVERLAP_LIMIT),
        "q6_mean": a["q6_mean"], "solid_fraction": a["solid_fraction"],
        "solid_fraction_limit": order.CRYSTAL_FRACTION,
        "crystallised": bool(a["solid_fraction"] > order.CRYSTAL_FRACTION),
        "banded": band["banded"], "banding": {k: v for k, v in band.items() if k != "profile"},
        "steady_detected": bool(state.get("steady_detected", False)),
    }
    regime["homogeneous_simple_shear"] = bool(regime["overlap_ok"] and not regime["crystallised"]
                                              and not regime["banded"] and regime["steady_detected"])
    return {
        "complete": True,
        "case": "SS",
        "stress_ratio": {**sp, "definition": "-<P_xy>/<P_yy>: shear stress over the imposed normal stress"},
        "volume_fraction": nu.as_dict(),
        "inertial_number": {**i_est.as_dict(), "imposed": scene.I,
                            "definition": "gamma_dot d (rho/<P_yy>)^(1/2), with the measured P_yy"},
        "temperature": {**temp.as_dict(), "definition": "T/(p/rho): one third of the mean square velocity about "
                        "the local mean gamma_dot (y - ylo) + the box's uniform drift (compute temp/deform, 3N-3 "
                        "degrees of freedom counted back to 3N, the drift taken off)",
                        "from_dumps": float(np.mean(a["temperature_frames"]))},
        "pressure_measured": {**pyy_est.as_dict(), "imposed": 1.0, "component": "P_yy (gradient direction)",
                              "mean_normal_stress": p_mean.as_dict()},
        "shear_rate": {"mean": p.gamma_dot, "se": 0.0, "n_samples": a["n_frames"], "se_reliable": True,
                       "imposed": p.gamma_dot, "profile_slope": slope.as_dict(),
                       "definition": "gamma_dot d (rho/p)^(1/2), p the imposed pressure: exact by the Lees-Edwards "
                                     "kinematics (the box's tilt rate over its height); profile_slope, the slope of "
                                     "the binned u_x(y) of the dump frames, checks it"},
        "normal_stresses": {"Pxx": stats.estimate(pxx).as_dict(), "Pzz": stats.estimate(ss["Pzz"][m]).as_dict()},
        "velocity_profile": band["profile"],
        "strain_production": (t_end - t0) * p.gamma_dot,
        "strain_total": (t_end - p.t_prep) * p.gamma_dot,
        "t_steady": t0,
        "t_production": t_end - t0,
        "n_spheres": p.n,
        "n_frames": a["n_frames"],
        "steps": int(ss["step"][-1]),
        "dt": p.dt, "collision_time": p.t_c,
        "wall_time_s": state.get("wall_time_s", math.nan),
        "harness_cpu_s": state.get("harness_cpu_s", math.nan),
        "stop_reason": stop_reason, "target_se": p.dem.target_se, "max_strain": p.dem.max_strain,
        "max_time": p.dem.max_time,
        "control": {"gain_per_strain": deckmod.GAIN, "controlled": "P_yy", "shear_rate_follows_height": True},
        "regime": regime,
        "resumed": state.get("resumed", 0),
        "scene": scene.to_dict(),
        "scene_hash": scene.hash,
        "versions": {"shearband": __version__, "lammps": lammps_version(folder), "python": sys.version.split()[0]},
    }
