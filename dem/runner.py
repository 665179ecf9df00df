"""Run a deck with LAMMPS under MPI, watch it, stop it at steady state and target error.

The harness starts ``mpirun -np N lmp -in deck.in -var control 1`` in the run folder and reads
LAMMPS's screen output and the table its case's control policy watches (walls.dat for the
plane shear, BB; ss.dat for the homogeneous simple shear, SS) while it runs.  The handshake is
deterministic: at the end of every segment of shear and production (after its restart file)
the deck waits until ``control.in`` carries that segment's step (``control_step``); the harness
writes it as soon as the segment's last row is there, deciding from the rows up to that step
only (dem/control.py, dem/ss/policy.py).  So two runs of a scene on the same number of ranks are
identical whatever the timing.  A folder with restart files is resumed from its newest restart
that the case resumes exactly, after the outputs written past it are cut off (dem/runfolder.py);
the deck goes on from the handshake of that restart's step, and the result is, byte for byte,
that of a run never interrupted (dem/RUNFOLDER.md, "Resume").  ``summary.json``
(dem/bb/summary.py, dem/ss/policy.py) is written last, atomically: a folder without it is never
finished.

The modules: runfolder (layout, tables, resume), process (the LAMMPS processes), control (the
decisions at segment boundaries), summary, cases (each case's deck, policy and summary); this
one puts them together for every case and shows the progress (dem/progress.py).
"""

from __future__ import annotations

import json
import logging
import math
import signal
import sys
import time

from dem import process
from dem.case import Case
from dem.control import phase_at, write_control
from dem.process import find_lmp, launch_command
from dem.progress import Progress
from dem.runfolder import (
    PHASES,
    SUMMARY,
    RunFolder,
    TableTail,
    read_phases,
    read_state,
    rotate_log,
    run_clock,
    write_state,
)
from theory.kit.errors import LammpsError, ParameterError, RankError, RunFolderError
from theory.kit.files import atomic_write, make_folder
from theory.kit.scene import Scene

log = logging.getLogger(__name__)

#: The LAMMPS ranks (recorded in state.json, so that a later call finds them if the harness was
#: killed outright) are looked up in /proc at the first segment boundary, when the launcher has
#: started them all, and then every PID_SCAN_EVERY seconds (a scan reads every process's stat).
PID_SCAN_EVERY = 60.0


def _size(path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1


def _check_ranks(rf: RunFolder, asked: int, launch: list[str]) -> bool:
    """process.check_ranks; a folder that several runs wrote keeps no restart to resume from."""
    try:
        return process.check_ranks(rf.path, asked, launch)
    except RankError:
        for r in rf.restarts():
            r.path.unlink(missing_ok=True)
        raise


def _holds_scene(folder, scene: Scene) -> bool:
    """Whether the folder's scene.toml is the scene's."""
    try:
        return Scene.load(folder / "scene.toml").hash == scene.hash
    except (OSError, ValueError, ParameterError):
        return False


def _prepare(rf: RunFolder, case: Case, scene: Scene, p) -> tuple[dict, dict, int]:
    """Resume from the newest restart that the case resumes exactly (``case.resumable``), or
    start afresh (deck written, old outputs removed).  Returns (state, the deck's resume
    variables, the step it starts from)."""
    folder = rf.path
    current = case.is_current(folder, p)  # deck.in (and walls.data) exactly the plan's
    restarts = rf.restarts() if current else []
    state = read_state(folder)
    if process.alive(state.get("lammps_pids")):
        raise RunFolderError(folder, f"LAMMPS is still running there (processes {state['lammps_pids']})")
    if not (restarts and state.get("scene_hash") == scene.hash):
        if folder.exists():
            rf.clear(case.tables, case.dumps)
        if current and _holds_scene(folder, scene):  # a deck `dem deck` wrote is kept as it is
            make_folder(folder / "restart")
        else:
            case.write_deck(scene, folder, exact=True, plan_=p)
        return {"scene_hash": scene.hash, "wall_time_s": 0.0}, {}, 0
    exact = [r for r in restarts if case.resumable(p, r.step, r.phase, r.carry)]
    if not exact:  # only by hand: the harness keeps a restart file that is resumable
        log.warning("%s: no restart file resumes it to the last digit; resuming from step %d", folder,
                    restarts[-1].step)
        state.setdefault("inexact_resumes", []).append(restarts[-1].step)
    r = (exact or restarts)[-1]
    step, phase = r.step, r.phase
    for name in case.resume_gaps(p, step, phase):  # marked, for the summary and the checks that read it
        state.setdefault("tables_resumed", {}).setdefault(name, []).append(step)
    resume = {"resume": "1", "resume_file": str(r.path.relative_to(folder)), "resume_phase": phase, **r.carry}
    rf.truncate(step, phase, case.tables, case.dumps)
    marks = {ev: (st, tt) for ev, st, tt in reversed(read_phases(folder / PHASES))}
    if phase == "prod":
        state["step_prod_begin"], state["t_prod_begin"] = marks["prod"]
        resume["t_prod_start"] = repr(state["t_prod_begin"])
    else:
        state.pop("t_prod_begin", None)
    if "shear" in marks:
        state["t_shear_begin"] = marks["shear"][1]
        resume["t_shear_start"] = repr(state["t_shear_begin"])
    rotate_log(folder)
    log.info("resuming %s from step %d (%s)", folder, step, phase)
    return state, resume, step


def run(case: Case, scene: Scene, out_dir, np: int = 2, launcher=None, progress: bool = True,
        exact: bool = False, echo: bool = False, poll: float = 1.0, lmp: str | None = None) -> dict:
    """Run (or resume, or just read back) the DEM of a scene with its ``case``
    (:class:`dem.case.Case`; :func:`dem.cases.run` looks it up); return the summary dict.  ``progress``: True (a bar on a terminal, else lines on stderr),
    False (none), or a callable that takes each progress line (dem/progress.py).  ``lmp``: the
    LAMMPS executable (:func:`dem.process.find_lmp`: it, else $SHEARBAND_LMP, else the
    environment's).  A run whose log shows other MPI processor grids than the ranks the
    launcher asked for is a RankError."""
    if not isinstance(np, int) or isinstance(np, bool) or np < 1:
        raise ParameterError("np", np, "must be a positive integer (MPI ranks)")
    folder = case.resolve_folder(scene, out_dir, exact)
    rf = RunFolder(folder)
    if rf.complete:
        if rf.scene.hash != scene.hash:  # pragma: no cover - the hash is in the name
            raise RunFolderError(folder, "belongs to another scene")
        if not case.is_current(folder, case.plan_in(scene, folder)):
            log.warning("%s: %s", folder, case.stale_note)
        return rf.summary
    p = case.plan_in(scene, folder)  # a deck written for the scene keeps its walls
    policy = case.policy(scene, p, folder)
    launch = launch_command(np, launcher)
    cmd = launch + [find_lmp(lmp), "-in", "deck.in", "-log", "log.lammps", "-var", "control", "1"]
    for k, v in policy.lammps_vars.items():
        cmd += ["-var", k, v]

    state, resume, step = _prepare(rf, case, scene, p)
    state.setdefault("scene_hash", scene.hash)
    state.setdefault("wall_time_s", 0.0)
    state["resumed"] = state.get("resumed", 0) + (1 if resume else 0)
    write_state(folder, state)
    flags = {"steady": 1 if resume.get("resume_phase") == "prod" else 0, "stop": 0}
    write_control(folder, flags["steady"], flags["stop"], -1)
    for k, v in resume.items():
        cmd += ["-var", k, v]
    log.info("running %s in %s", " ".join(cmd), folder)

    display = Progress(policy, say=progress if callable(progress) else None) if progress else None
    clock = run_clock(state)  # the time so far, in state.json at every boundary

    proc = process.start(cmd, folder)
    state["lammps_pids"] = [proc.pid]
    write_state(folder, state)
    policy.warm_up()
    out = process.ScreenReader(proc.stdout, sys.stdout if echo else None, every=p.n_seg)
    phase = resume.get("resume_phase", "prep")
    last = {"sp": math.nan, "se": math.nan}
    tail = TableTail(folder / policy.table, policy.columns)
    n_rows = 0
    # the last segment boundary decided: a resumed run decides again at its restart's step (the
    # deck waits there, as the run that wrote the restart file did)
    decided = step - 1 if resume else step
    t_pids = -math.inf  # the first scan at the first boundary
    asked, grid_seen = process.ranks_asked(np, launch), False
    old_term = process.on_sigterm()
    marks, marks_size, kept = [], -1, []  # phase marks (and phases.txt's size), boundaries since the start
    fresh_output = False  # look at the table at once, then at each segment's end
    try:
        while True:
            # the table is read again when LAMMPS prints the thermo line of a segment boundary not
            # decided yet, or when nothing came for `poll` seconds (a launcher that holds the
            # output back)
            if out.step <= decided and fresh_output:
                if out.eof:
                    break
                fresh_output = out.wait(poll)
                continue
            rows = tail.update()
            fresh = rows[n_rows:, 0]
            n_rows = len(rows)
            boundaries = [int(s) for s in fresh if int(s) % p.n_seg == 0 and int(s) > decided]
            if boundaries:
                if not grid_seen:  # one run of the ranks asked, seen as soon as LAMMPS logs its grid
                    grid_seen = _check_ranks(rf, asked, launch)
                ser = policy.series(rows)
                size = _size(folder / PHASES)
                if size != marks_size:  # the deck appends a mark when a phase starts
                    marks, marks_size = read_phases(folder / PHASES), size
                first = {}
                for ev, st, tt in marks:
                    first.setdefault(ev, (st, tt))
                for S in boundaries:
                    # LAMMPS waits at S for control.in stamped S: decide from the rows up to S only
                    phase = phase_at(marks, S, phase)
                    d = policy.decide(ser, S, phase, first, flags["steady"], flags["stop"])
                    if d["steady"] and not flags["steady"]:
                        state["steady_detected"] = True
                        state["t_steady_window"] = d["t_steady_window"]
                        state["steady_decided_step"] = S
                    if d["stop"] and not flags["stop"]:
                        state["stop_requested_at"] = d["t_now"]
                        state["stop_decided_step"] = S
                    flags = {"steady": d["steady"], "stop": d["stop"]}
                    if math.isfinite(d["sp"]):
                        last = {"sp": d["sp"], "se": d["se"]}
                    write_control(folder, flags["steady"], flags["stop"], S)
                    decided = S
                # bookkeeping, after LAMMPS has been let go
                if "shear" in first:
                    state["t_shear_begin"] = first["shear"][1]
                if "prod" in first:
                    state["step_prod_begin"], state["t_prod_begin"] = first["prod"]
                clock()
                write_state(folder, state)
                # the newest two complete restart files are kept (the one at the last boundary
                # may still be written): the one three boundaries back goes
                kept.extend(boundaries)
                while len(kept) > 3:
                    (folder / "restart" / f"step.{kept.pop(0)}.restart").unlink(missing_ok=True)
                if display is not None:
                    display.update(phase, float(ser["t"][-1]), last["sp"], last["se"],
                                   first["prod"][1] if "prod" in first else None)
            if out.eof:
                break
            if decided > step and time.monotonic() - t_pids > PID_SCAN_EVERY:  # the ranks, for a clean kill
                t_pids = time.monotonic()
                pids = [proc.pid] + process.descendants(proc.pid)
                if pids != state["lammps_pids"]:
                    state["lammps_pids"] = pids
                    clock()
                    write_state(folder, state)
            # returns when LAMMPS writes (the thermo line of a boundary comes right after the
            # segment's last row), or after `poll` seconds if a launcher holds the output back
            fresh_output = out.wait(poll)
        proc.wait()
    except BaseException:
        process.stop(proc, state.get("lammps_pids", []))
        clock()  # keep the time spent so far: a resumed run adds to it
        write_state(folder, state)
        raise
    finally:
        out.close()
        tail.close()
        policy.close()
        if display is not None:
            display.close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    state.pop("lammps_pids", None)
    clock()
    write_state(folder, state)
    _check_ranks(rf, asked, launch)
    done, tail_text = process.finished(folder, out)
    if proc.returncode != 0 or not done:
        raise LammpsError(proc.returncode, tail_text, cmd, str(folder))
    rf.prune_restarts()
    if state.get("resumed"):
        rf.tidy(case.tables)
    return _write_summary(case, folder, scene, p, state)


def _write_summary(case: Case, folder, scene: Scene, p, state: dict) -> dict:
    summary = case.summarise(folder, scene, p, state)
    atomic_write(folder / SUMMARY, json.dumps(summary, indent=2, allow_nan=True) + "\n")
    return summary


def resummarise(case: Case, rf: RunFolder) -> dict:
    """Write the summary.json of ``rf``, a finished run folder (:meth:`RunFolder.open`), again,
    from its tables, dumps and state by this harness's summary (the run itself is not touched);
    return it."""
    return _write_summary(case, rf.path, rf.scene, case.plan_in(rf.scene, rf.path), read_state(rf.path))
