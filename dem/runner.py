"""Run a deck with LAMMPS under MPI, watch it, stop it at steady state and target error.

The harness starts ``mpirun -np N lmp -in deck.in -var control 1`` in the run folder and reads
LAMMPS's screen output and ``walls.dat`` while it runs.  The handshake is deterministic: at the
end of every segment of shear and production (after its restart file) the deck waits until
``control.in`` carries that segment's step (``control_step``); the harness writes it as soon as
the segment's last walls.dat row is there, deciding from the rows up to that step only:
``steady = 1`` when the wall tractions and the gap are steady, ``stop = 1`` when the standard
error of s/p has reached the target.  So two runs of a scene on the same number of ranks are
identical whatever the timing.  A folder with restart files is resumed from its last complete
restart, after the outputs written past it are cut off, so the result is that of a run never
interrupted (statistically: the trajectory after a restart differs in round-off).
``summary.json`` is written last, atomically: a folder without it is never finished.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import re
import selectors
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from theory.errors import ParameterError
from theory.fileio import atomic_write
from theory.scene import Scene

from . import deck as deckmod
from . import order, stats
from .errors import LammpsError, RunFolderError

log = logging.getLogger(__name__)

SUMMARY = "summary.json"
STATE = "state.json"
CONTROL = "control.in"
#: Longest shear phase the harness allows before production starts anyway.
T_SHEAR_MAX = 400.0
#: Steady-state windows: max(T_WINDOW_MIN, T_WINDOW_STRAIN / U, T_WINDOW_GAP_STRAIN gap/U) time
#: units, the gap estimated as H pi/(6 NU_GAP): at least 5 d of wall travel and half a strain of
#: the whole gap per window, so that a thick layer (whose gap and profile relax over about one
#: gap/U) is not taken as steady while it still settles; H <= 11 keeps max(5, 5/U).
T_WINDOW_MIN = 5.0
T_WINDOW_STRAIN = 5.0
T_WINDOW_GAP_STRAIN = 0.5
NU_GAP = 0.6
#: Production lasts at least this many windows and walls.dat rows before the error may stop it.
MIN_PROD_WINDOWS = 2
MIN_PROD_ROWS = 128
WALLS_COLUMNS = ["step", "time", "gap", "Ftop_x", "Ftop_y", "Ftop_z", "Fbot_x", "Fbot_y", "Fbot_z",
                 "y_wall_bottom", "y_wall_top", "vtop_x", "vtop_y"]
DIAG_COLUMNS = ["step", "time", "ke_flow", "max_overlap", "clear_bottom", "clear_top"]
#: Regime limits (the theory describes rigid, collisional, disordered flow between walls in contact).
OVERLAP_LIMIT = 0.01


# ---------------------------------------------------------------------------- executables
def find_executable(name: str) -> str:
    """``name`` beside sys.executable (the environment's bin/), else on PATH."""
    here = Path(sys.executable).parent / name
    if here.exists() and os.access(here, os.X_OK):
        return str(here)
    found = shutil.which(name)
    if found:
        return found
    raise ParameterError(name, None, f"executable not found beside {sys.executable} or on PATH "
                         "(install the dem extra: pip install 'shearband[dem]')")


def launch_command(np_: int, launcher: str | list[str] | None) -> list[str]:
    if launcher:
        return shlex.split(launcher) if isinstance(launcher, str) else list(launcher)
    return [find_executable("mpirun"), "-np", str(np_)]


# ---------------------------------------------------------------------------- file helpers
def read_table(path: Path, columns: list[str]) -> np.ndarray:
    """Numeric rows of a fix ave/time file (comment lines skipped), shape (n, len(columns))."""
    if not path.exists():
        return np.empty((0, len(columns)))
    rows = []
    with path.open() as fh:
        for line in fh:
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            if len(parts) != len(columns):
                continue  # a line being written
            try:
                rows.append([float(x) for x in parts])
            except ValueError:
                continue
    return np.array(rows).reshape(-1, len(columns))


def _truncate_table(path: Path, last_step: int) -> None:
    """Drop the rows of a fix ave/time or ave/chunk file written after last_step."""
    if not path.exists():
        return
    out, skip = [], False
    for line in path.read_text().splitlines(keepends=True):
        if line.startswith("#"):
            out.append(line)
            continue
        parts = line.split()
        if not parts:
            continue
        if len(parts) in (3, 4) and not line.startswith(" "):  # ave/chunk block header: step nchunks total
            skip = int(float(parts[0])) > last_step
        elif not line.startswith(" "):  # ave/time row
            skip = int(float(parts[0])) > last_step
        if not skip:
            out.append(line)
    atomic_write(path, "".join(out))


def _truncate_dump(path: Path, last_step: int) -> None:
    """Drop the frames of a dump at or after last_step (the resumed run writes that one again)."""
    if not path.exists():
        return
    keep = []
    with path.open() as fh:
        frame: list[str] = []
        step = None
        for line in fh:
            if line.startswith("ITEM: TIMESTEP"):
                if frame and step is not None and step < last_step:
                    keep.append("".join(frame))
                frame, step = [line], None
                continue
            if step is None and frame and frame[-1].startswith("ITEM: TIMESTEP"):
                step = int(line.split()[0])
            frame.append(line)
        if frame and step is not None and step < last_step:
            keep.append("".join(frame))
    atomic_write(path, "".join(keep))


def read_phases(path: Path) -> list[tuple[str, int, float]]:
    """The phase marks the deck appends to phases.txt: (phase or "done", step, time)."""
    out = []
    try:
        text = path.read_text()
    except OSError:
        return out
    for line in text.splitlines():
        m = re.match(r"SHEARBAND (phase (\w+)|done) step (\d+) time (\S+)", line.strip())
        if m:
            out.append((m.group(2) or "done", int(m.group(3)), float(m.group(4))))
    return out


def _truncate_phases(path: Path, last_step: int) -> None:
    """Drop the marks after last_step, and the mark of the phase entered at last_step (the
    resumed invocation prints it again)."""
    if path.exists():
        keep = [f"SHEARBAND {'done' if ev == 'done' else 'phase ' + ev} step {st} time {tt!r}\n"
                for ev, st, tt in read_phases(path) if st < last_step]
        atomic_write(path, "".join(keep))


class _Tail:
    """Reads the rows appended to a fix ave/time file since the last call (complete lines only)."""

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.ncol = path, len(columns)
        self.offset = 0
        self._array = np.empty((0, self.ncol))

    def update(self) -> np.ndarray:
        """All the rows so far (only the new bytes are read and parsed)."""
        try:
            with self.path.open("rb") as fh:
                fh.seek(self.offset)
                chunk = fh.read()
        except OSError:
            return self._array
        end = chunk.rfind(b"\n") + 1
        self.offset += end
        rows = []
        for line in chunk[:end].decode(errors="replace").splitlines():
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            if len(parts) == self.ncol:
                try:
                    rows.append([float(x) for x in parts])
                except ValueError:
                    pass
        if rows:
            self._array = np.concatenate([self._array, np.array(rows)])
        return self._array


# ---------------------------------------------------------------------------- run folder
class RunFolder:
    """A run folder: ``complete`` only when summary.json says so and matches scene.toml."""

    def __init__(self, path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r}, complete={self.complete})"

    @property
    def complete(self) -> bool:
        try:
            summary = json.loads((self.path / SUMMARY).read_text())
            scene = Scene.load(self.path / "scene.toml")
        except (OSError, ValueError, Exception):  # noqa: BLE001 - anything unreadable is incomplete
            return False
        return summary.get("complete") is True and summary.get("scene_hash") == scene.hash

    @property
    def summary(self) -> dict:
        if not self.complete:
            raise RunFolderError(str(self.path), "incomplete (no valid summary.json): run `shearband dem run` again to resume")
        return json.loads((self.path / SUMMARY).read_text())

    @property
    def scene(self) -> Scene:
        try:
            return Scene.load(self.path / "scene.toml")
        except ParameterError as exc:
            raise RunFolderError(str(self.path), f"no readable scene.toml ({exc})") from None

    def walls(self) -> dict:
        a = read_table(self.path / "walls.dat", WALLS_COLUMNS)
        return {c: a[:, k] for k, c in enumerate(WALLS_COLUMNS)}

    def restarts(self) -> list[tuple[int, str, Path]]:
        """Complete restart files, oldest first: (step, phase, path)."""
        index = self.path / "restart" / "index.txt"
        out = []
        if index.exists():
            for line in index.read_text().splitlines():
                m = re.match(r"SHEARBAND restart (\d+) (\w+)", line.strip())
                if m:
                    f = self.path / "restart" / f"step.{m.group(1)}.restart"
                    if f.exists():
                        out.append((int(m.group(1)), m.group(2), f))
        return out


# ---------------------------------------------------------------------------- the harness
class _Output:
    """LAMMPS's screen output, read in the harness's own thread: keeps the tail (for error
    messages) and returns from wait() as soon as LAMMPS writes.  LAMMPS flushes its screen at
    each thermo line (thermo_modify flush yes), and the thermo line of a segment's last step
    comes right after that step's walls.dat row."""

    def __init__(self, stream, sink=None):
        self.fd = stream.fileno()
        os.set_blocking(self.fd, False)
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.fd, selectors.EVENT_READ)
        self.sink = sink
        self.buf = b""
        self.tail: deque[str] = deque(maxlen=60)
        self.eof = False

    def wait(self, timeout: float) -> None:
        """Wait up to `timeout` s for output and read all there is (sets eof at the end)."""
        if self.eof or not self.sel.select(timeout):
            return
        while True:
            try:
                chunk = os.read(self.fd, 1 << 16)
            except BlockingIOError:
                break
            if not chunk:
                self.eof = True
                break
            self.buf += chunk
        *lines, self.buf = self.buf.split(b"\n")
        if self.eof and self.buf:
            lines, self.buf = lines + [self.buf], b""
        for raw in lines:
            line = raw.decode(errors="replace")
            self.tail.append(line)
            if self.sink:
                self.sink.write(line + "\n")

    def close(self) -> None:
        self.sel.close()


def _series(w: dict, area: float, p: float = 1.0) -> dict:
    s = (w["Fbot_x"] - w["Ftop_x"]) / (2.0 * area)
    return {"t": w["time"], "s_over_p": s / p, "p_top": w["Ftop_y"] / area, "p_bottom": -w["Fbot_y"] / area,
            "gap": w["gap"], "step": w["step"]}


def _window(U: float, H: float) -> float:
    """Length of one steady-state window for a scene of velocity U and hold-up H."""
    if U <= 0:
        return T_WINDOW_MIN
    gap = H * math.pi / (6.0 * NU_GAP)
    return max(T_WINDOW_MIN, T_WINDOW_STRAIN / U, T_WINDOW_GAP_STRAIN * gap / U)


def _progress_bar(enabled: bool, total: float):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=round(total, 1), unit="t", file=sys.stderr, dynamic_ncols=True,
                bar_format="{desc} {percentage:3.0f}%|{bar}| t={n:.1f}/{total:.0f} [{elapsed}<{remaining}] {postfix}")


def run(scene: Scene, out_dir, np: int = 2, launcher=None, progress: bool = True, exact: bool = False,
        echo: bool = False, poll: float = 1.0) -> dict:
    """Run (or resume, or just read back) the DEM of a scene; return the summary dict."""
    if not isinstance(np, int) or isinstance(np, bool) or np < 1:
        raise ParameterError("np", np, "must be a positive integer (MPI ranks)")
    p = deckmod.plan(scene)
    folder = deckmod.resolve_folder(scene, out_dir, exact)
    rf = RunFolder(folder)
    if rf.complete:
        if rf.scene.hash != scene.hash:  # pragma: no cover - the hash is in the name
            raise RunFolderError(str(folder), "belongs to another scene")
        if not deckmod.is_current(folder, p):
            log.warning("%s: %s", folder, deckmod.STALE_NOTE)
        return rf.summary

    restarts = rf.restarts() if (folder / "deck.in").exists() else []
    state = _read_state(folder)
    if _alive(state.get("lammps_pids")):
        raise RunFolderError(str(folder), f"LAMMPS is still running there (processes {state['lammps_pids']})")
    if restarts and state.get("scene_hash") == scene.hash:
        step, phase, rfile = restarts[-1]
        resume = {"resume": "1", "resume_file": str(rfile.relative_to(folder)), "resume_phase": phase}
        _truncate_phases(folder / "phases.txt", step)
        marks = {ev: (st, tt) for ev, st, tt in reversed(read_phases(folder / "phases.txt"))}
        if phase == "prod":
            state["step_prod_begin"], state["t_prod_begin"] = marks["prod"]
            resume["t_prod_start"] = repr(state["t_prod_begin"])
        else:
            state.pop("t_prod_begin", None)
        if "shear" in marks:
            state["t_shear_begin"] = marks["shear"][1]
        for name in ("walls.dat", "diag.dat", "chunks.dat"):
            _truncate_table(folder / name, step)
        for name in ("production.dump", "contacts.dump"):
            _truncate_dump(folder / name, step)
        if (folder / "log.lammps").exists():
            k = 1
            while (folder / f"log.part{k}.lammps").exists():
                k += 1
            os.replace(folder / "log.lammps", folder / f"log.part{k}.lammps")
        log.info("resuming %s from step %d (%s)", folder, step, phase)
    else:
        if folder.exists():
            for name in ("walls.dat", "diag.dat", "chunks.dat", "production.dump", "contacts.dump",
                         "log.lammps", "phases.txt", SUMMARY, STATE, CONTROL):
                (folder / name).unlink(missing_ok=True)
            shutil.rmtree(folder / "restart", ignore_errors=True)
        deckmod.write_deck(scene, folder, exact=True, plan_=p)
        state = {"scene_hash": scene.hash, "wall_time_s": 0.0}
        resume = {}
        step = 0
    state.setdefault("scene_hash", scene.hash)
    state.setdefault("wall_time_s", 0.0)
    state["resumed"] = state.get("resumed", 0) + (1 if resume else 0)
    _write_state(folder, state)

    steady_flag = 1 if resume.get("resume_phase") == "prod" else 0
    stop_flag = 0
    decided = step  # the last segment boundary decided (a resumed run starts at its restart's step)
    _write_control(folder, steady_flag, stop_flag, -1)

    lmp = find_executable("lmp")
    cmd = launch_command(np, launcher) + [lmp, "-in", "deck.in", "-log", "log.lammps", "-var", "control", "1",
                                           "-var", "t_shear", repr(T_SHEAR_MAX)]
    for k, v in resume.items():
        cmd += ["-var", k, v]
    log.info("running %s in %s", " ".join(cmd), folder)

    dem = p.dem
    window = _window(scene.U, scene.H)
    bar = _progress_bar(progress, p.t_prep + 4 * window + dem.max_time)
    t_start = time.monotonic()
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    proc = subprocess.Popen(cmd, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=env, start_new_session=True)
    state["lammps_pids"] = [proc.pid]
    _write_state(folder, state)
    out = _Output(proc.stdout, sys.stdout if echo else None)
    phase = resume.get("resume_phase", "prep")
    last = {"sp": math.nan, "se": math.nan}
    tail = _Tail(folder / "walls.dat", WALLS_COLUMNS)
    n_rows = 0
    scan_from = None  # where the steady-state scan goes on (windows before it are complete and rejected)
    written = copy.deepcopy(state)  # state.json as last written

    def save_state():
        nonlocal written
        if state != written:
            _write_state(folder, state)
            written = copy.deepcopy(state)

    t_pids = time.monotonic()
    cpu0 = time.process_time()
    old_term = _on_sigterm()
    try:
        while True:
            wa = tail.update()
            fresh = wa[n_rows:, 0]
            n_rows = len(wa)
            boundaries = [int(s) for s in fresh if int(s) % p.n_seg == 0 and int(s) > decided]
            if boundaries:
                w = {c: wa[:, k] for k, c in enumerate(WALLS_COLUMNS)}
                ser = _series(w, p.wall_area)
                marks = read_phases(folder / "phases.txt")
                first = {}
                for ev, st, tt in marks:
                    first.setdefault(ev, (st, tt))
                for S in boundaries:
                    # LAMMPS waits at S for control.in stamped S: decide from the rows up to S only
                    phase = _phase_at(marks, S, phase)
                    d = _decide(ser, S, phase, first, window, dem, steady_flag, stop_flag, scan_from)
                    scan_from = d["scan_from"]
                    if d["steady"] and not steady_flag:
                        state["steady_detected"] = True
                        state["t_steady_window"] = d["t_steady_window"]
                        state["steady_decided_step"] = S
                    if d["stop"] and not stop_flag:
                        state["stop_requested_at"] = d["t_now"]
                        state["stop_decided_step"] = S
                    steady_flag, stop_flag = d["steady"], d["stop"]
                    if math.isfinite(d["sp"]):
                        last = {"sp": d["sp"], "se": d["se"]}
                    _write_control(folder, steady_flag, stop_flag, S)
                    decided = S
                # bookkeeping, after LAMMPS has been let go
                if "shear" in first:
                    state["t_shear_begin"] = first["shear"][1]
                if "prod" in first:
                    state["step_prod_begin"], state["t_prod_begin"] = first["prod"]
                save_state()
                _prune_restarts(rf)
                if bar is not None:
                    t_prod0 = first["prod"][1] if "prod" in first else None
                    _update_bar(bar, phase, float(ser["t"][-1]), last, t_prod0, dem, time.monotonic() - t_start)
            if out.eof:
                break
            if time.monotonic() - t_pids > 5.0:  # the ranks, for a clean kill (a /proc scan: not too often)
                t_pids = time.monotonic()
                pids = [proc.pid] + descendants(proc.pid)
                if pids != state["lammps_pids"]:
                    state["lammps_pids"] = pids
                    save_state()
            # returns when LAMMPS writes (the thermo line that ends a segment comes right after the
            # segment's last walls.dat row), or after `poll` seconds if a launcher holds the output back
            out.wait(poll)
        proc.wait()
    except BaseException:
        _kill(proc, state.get("lammps_pids", []))
        # keep the time spent so far: a resumed run adds to it
        state["wall_time_s"] = state.get("wall_time_s", 0.0) + (time.monotonic() - t_start)
        state["harness_cpu_s"] = state.get("harness_cpu_s", 0.0) + (time.process_time() - cpu0)
        _write_state(folder, state)
        raise
    finally:
        out.close()
        if bar is not None:
            bar.close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    rc = proc.returncode
    state.pop("lammps_pids", None)
    state["wall_time_s"] = state.get("wall_time_s", 0.0) + (time.monotonic() - t_start)
    state["harness_cpu_s"] = state.get("harness_cpu_s", 0.0) + (time.process_time() - cpu0)
    _write_state(folder, state)
    tail_text = _log_tail(folder, out)
    if rc != 0 or "SHEARBAND done" not in tail_text and not _log_has_done(folder):
        raise LammpsError(rc, tail_text, cmd, str(folder))
    _prune_restarts(rf)
    summary = summarise(folder, scene, p, state)
    atomic_write(folder / SUMMARY, json.dumps(summary, indent=2, allow_nan=True) + "\n")
    return summary


def _on_sigterm():
    """While LAMMPS runs, SIGTERM ends the harness as Ctrl-C does (LAMMPS is stopped, the state
    kept for a resume), instead of leaving the ranks waiting at the next segment boundary.
    Returns the handler to restore (None when not in the main thread, where it cannot be set)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    return signal.signal(signal.SIGTERM, handler)


def _phase_at(marks, step: int, default: str) -> str:
    """The phase of the segment that ends at `step`: that of the last mark before it (a mark at
    `step` itself opens the next segment)."""
    phase = default
    for ev, st, _ in marks:
        if st < step:
            phase = ev
    return phase


def _decide(ser: dict, step: int, phase: str, first: dict, window: float, dem, steady: int, stop: int,
            scan_from: float | None = None) -> dict:
    """The harness's decision at the segment boundary `step`, from the walls.dat rows up to it:
    steady (end the shear phase) and stop (end production).  A pure function of the data, so a
    run is reproducible whatever the timing.  `scan_from` (the "scan_from" of the previous
    decision) only saves work: the steady-state windows already complete and rejected."""
    m = ser["step"] <= step
    t = ser["t"][m]
    out = {"steady": steady, "stop": stop, "t_steady_window": None, "t_now": float(t[-1]) if len(t) else math.nan,
           "sp": math.nan, "se": math.nan, "scan_from": scan_from}
    if phase == "shear" and not steady and "shear" in first and len(t):
        start, out["scan_from"] = stats.steady_scan(t, [ser["s_over_p"][m], ser["gap"][m]], window, first["shear"][1],
                                                    scan_from)
        if start is not None:
            out["steady"], out["t_steady_window"] = 1, start
    if phase == "prod" and "prod" in first and len(t):
        t_prod0 = first["prod"][1]
        mp = t > t_prod0 + 1e-9
        est = stats.estimate(ser["s_over_p"][m][mp])
        out["sp"], out["se"] = est.mean, est.se
        dur = out["t_now"] - t_prod0
        if (not stop and est.n >= MIN_PROD_ROWS and dur >= MIN_PROD_WINDOWS * window and math.isfinite(est.se)
                and est.se <= dem.target_se * abs(est.mean)):
            out["stop"] = 1
    return out


def _prune_restarts(rf: RunFolder, keep: int = 2) -> None:
    """Delete all but the newest `keep` complete restart files."""
    for _, _, f in rf.restarts()[:-keep]:
        f.unlink(missing_ok=True)


def _update_bar(bar, phase, t_now, last, t_prod0, dem, wall):
    """Refresh the progress bar; a display problem never stops the run."""
    try:
        _draw_bar(bar, phase, t_now, last, t_prod0, dem, wall)
    except Exception:  # noqa: BLE001 - the bar is cosmetic
        pass


def _draw_bar(bar, phase, t_now, last, t_prod0, dem, wall):
    sp = last["sp"]
    post = f"s/p={sp:.4f}±{last['se']:.4f}" if math.isfinite(sp) and math.isfinite(last["se"]) else ""
    if phase == "prod" and t_prod0 is not None and math.isfinite(last["se"]) and last["se"] > 0 and math.isfinite(sp):
        dur = max(t_now - t_prod0, 1e-9)
        need = min(dur * (last["se"] / (dem.target_se * abs(sp))) ** 2, dem.max_time)
        rate = t_now / max(wall, 1e-9)
        left = max(0.0, need - dur) / max(rate, 1e-9)
        post += f" left≈{left:.0f}s"
        bar.total = round(t_prod0 + need, 1)
    # tqdm drops a total that n has passed (and '{total:.0f}' then fails): keep total ahead
    bar.total = max(bar.total, round(t_now, 1) + 0.1)
    bar.n = round(min(t_now, bar.total), 1)
    bar.set_description_str(phase)
    bar.set_postfix_str(post)
    bar.refresh()


def _proc_table() -> dict[int, tuple[int, str]]:
    """pid -> (parent pid, state) of every process (Linux /proc)."""
    table = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        table[int(stat.parent.name)] = (int(fields[1]), fields[0])
    return table


def descendants(pid: int) -> list[int]:
    """The processes started, directly or not, by pid (MPI launchers put ranks in sessions of
    their own, so a process group does not reach them)."""
    table = _proc_table()
    children: dict[int, list[int]] = {}
    for p, (pp, _) in table.items():
        children.setdefault(pp, []).append(p)
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pids) -> bool:
    """Whether any of the recorded LAMMPS processes still runs (zombies do not count)."""
    if not pids:
        return False
    table = _proc_table()
    for pid in pids:
        if pid in table and table[pid][1] != "Z":
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if any(k in cmd for k in (b"lmp", b"mpirun", b"mpiexec", b"hydra", b"srun")):
                return True
    return False


def kill_processes(pids, sig=signal.SIGKILL) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def _kill(proc, known=()):
    if proc.poll() is None or _alive(list(known)):
        pids = sorted(set(descendants(proc.pid)) | set(known))
        kill_processes([proc.pid] + pids, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        time.sleep(0.5)
        kill_processes([proc.pid] + pids, signal.SIGKILL)


def _log_tail(folder: Path, reader: _Output, n: int = 30) -> str:
    f = folder / "log.lammps"
    if f.exists():
        lines = f.read_text(errors="replace").splitlines()
        if lines:
            extra = [ln for ln in reader.tail if ln.startswith("ERROR") and ln not in lines[-n:]]
            return "\n".join(lines[-n:] + extra)
    return "\n".join(list(reader.tail)[-n:])


def _log_has_done(folder: Path) -> bool:
    f = folder / "log.lammps"
    return f.exists() and "SHEARBAND done" in f.read_text(errors="replace")


def _read_state(folder: Path) -> dict:
    try:
        return json.loads((folder / STATE).read_text())
    except (OSError, ValueError):
        return {}


def _write_state(folder: Path, state: dict) -> None:
    atomic_write(folder / STATE, json.dumps(state, indent=2) + "\n")


def _write_control(folder: Path, steady: int, stop: int, step: int) -> None:
    """control.in for the segment boundary `step` (the deck waits for control_step >= its step)."""
    atomic_write(folder / CONTROL, f"# written by the shearband harness at the segment boundary {step}\n"
                  f"variable steady equal {steady}\nvariable stop equal {stop}\n"
                  f"variable control_step equal {step}\n")


def lammps_version(folder: Path) -> str:
    for name in ["log.lammps"] + sorted(p.name for p in folder.glob("log.part*.lammps")):
        f = folder / name
        if f.exists():
            first = f.read_text(errors="replace").splitlines()[:1]
            if first and first[0].startswith("LAMMPS"):
                return first[0].strip()
    return "unknown"


# ---------------------------------------------------------------------------- summary
def summarise(folder: Path, scene: Scene, p: deckmod.Plan, state: dict) -> dict:
    from theory import __version__

    rf = RunFolder(folder)
    w = rf.walls()
    ser = _series(w, p.wall_area)
    t0 = state["t_prod_begin"]
    m = ser["t"] > t0 + 1e-9
    sp = stats.estimate(ser["s_over_p"][m])
    pt, pb = stats.estimate(ser["p_top"][m]), stats.estimate(ser["p_bottom"][m])
    gap = stats.estimate(ser["gap"][m])
    yb, yt = stats.blocked_se(w["y_wall_bottom"][m]), stats.blocked_se(w["y_wall_top"][m])  # means only
    diag = read_table(folder / "diag.dat", DIAG_COLUMNS)
    dm = diag[:, 1] > t0 + 1e-9 if len(diag) else np.zeros(0, bool)
    max_overlap = float(diag[dm, 3].max()) if dm.any() else math.nan
    clear_min = float(min(diag[dm, 4].min(), diag[dm, 5].min())) if dm.any() else math.nan
    lift_rows = int(np.sum(w["Ftop_y"][m] <= 0.0))
    t_end = float(ser["t"][-1]) if len(ser["t"]) else math.nan
    t_prod = t_end - t0
    stop_reason = "target_se" if (math.isfinite(sp.se) and sp.se <= p.dem.target_se * abs(sp.mean)) else "max_time"
    steps_total = int(w["step"][-1]) if len(w["step"]) else 0
    regime = {
        "max_overlap": max_overlap,
        "overlap_limit": OVERLAP_LIMIT,
        "overlap_ok": bool(max_overlap <= OVERLAP_LIMIT),
        "min_clearance": clear_min,
        "escaped_none": bool(clear_min > 0),
        "top_wall_lift_rows": lift_rows,
        "wall_in_contact": lift_rows == 0,
        "steady_detected": bool(state.get("steady_detected", False)),
    }
    try:
        lo = order.layer_order(folder / "production.dump", p.Lx, p.Lz)
    except (OSError, ValueError, IndexError):
        lo = {"q6_mean": math.nan, "solid_fraction": math.nan}
    regime.update(lo)
    try:
        last = order.last_frames(folder / "production.dump", 1)[-1]
        n_dumped = int(np.sum(last["type"] == 1))
    except (OSError, ValueError, IndexError):
        n_dumped = -1
    if n_dumped != p.n_flow:
        raise RunFolderError(str(folder), f"production.dump holds {n_dumped} flowing spheres, the deck asked for "
                             f"{p.n_flow} (insertion incomplete?)")
    regime["solid_fraction_limit"] = order.CRYSTAL_FRACTION
    regime["crystallised"] = bool(lo["solid_fraction"] > order.CRYSTAL_FRACTION)
    regime["in_theory_regime"] = bool(regime["overlap_ok"] and regime["escaped_none"] and regime["wall_in_contact"]
                                      and regime["steady_detected"] and not regime["crystallised"])
    return {
        "complete": True,
        "stress_ratio": sp.as_dict(),
        "pressure_measured": {"top": pt.as_dict(), "bottom": pb.as_dict(), "imposed": 1.0},
        "gap": {**gap.as_dict(), "definition": "y_wall_top - y_wall_bottom: distance between the centre planes "
                "(mean centre heights) of the two walls' spheres, in d",
                "y_wall_bottom": yb.mean, "y_wall_top": yt.mean},
        "t_steady": t0,
        "t_shear_begin": state.get("t_shear_begin"),
        "t_production": t_prod,
        "step_production_begin": state.get("step_prod_begin"),
        "n_flow": p.n_flow,
        "n_wall": p.n_wall,
        "n_wall_bottom": p.bottom.n,
        "n_wall_top": p.top.n,
        "wall_area": p.wall_area,
        "Lx": p.Lx,
        "Lz": p.Lz,
        "steps": steps_total,
        "wall_time_s": state.get("wall_time_s", math.nan),
        "harness_cpu_s": state.get("harness_cpu_s", math.nan),
        "dt": p.dt,
        "collision_time": p.t_c,
        "stop_reason": stop_reason,
        "target_se": p.dem.target_se,
        "max_time": p.dem.max_time,
        "timestep_between_frames": p.n_dump,
        "time_between_frames": p.n_dump * p.dt,
        "walls": {
            "layout": p.bottom.layout,
            "psi": scene.psi,
            "psi_realised": {"bottom": p.bottom.psi, "top": p.top.psi},
            "psi_convention": p.dem.psi_convention or "density",
            "psi_by_convention": {"bottom": deckmod.walls.realised_psis(p.bottom),
                                  "top": deckmod.walls.realised_psis(p.top)},
            "mu_wall": p.scene.mu if p.dem.mu_wall is None else p.dem.mu_wall,
            "density_target": deckmod.walls.density_from_psi(scene.psi),
            "density_realised": {"bottom": p.bottom.density, "top": p.top.density},
            "largest_hole": {"bottom": p.bottom.largest_hole(), "top": p.top.largest_hole()},
            "plane_load_share": {"normal": 0.0, "shear": 0.0,
                                 "why": "no hole of the arrays admits a flowing sphere to the plane (largest "
                                        "hole < d); min_clearance > 0 confirms it for this run"},
        },
        "regime": regime,
        "resumed": state.get("resumed", 0),
        "scene": scene.to_dict(),
        "scene_hash": scene.hash,
        "versions": {"shearband": __version__, "lammps": lammps_version(folder), "python": sys.version.split()[0]},
    }
