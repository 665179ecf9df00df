"""LAMMPS as a process: finding the executables, starting it under the MPI launcher, reading its
screen output, finding and stopping its ranks, reading its log.

MPI launchers put the ranks in sessions of their own, so stopping a run means naming every
process that the launcher started (:func:`descendants`, from Linux's /proc).
"""

from __future__ import annotations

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

from theory.kit.errors import LaunchError, ParameterError, RankError

#: Words of a command line that mark a process as part of a LAMMPS run.
LAUNCHED = (b"lmp", b"mpirun", b"mpiexec", b"hydra", b"srun")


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


#: The environment variable that names the LAMMPS executable when ``--lmp`` does not.
LMP_ENV = "SHEARBAND_LMP"


def find_lmp(given: str | None = None) -> str:
    """The LAMMPS executable: ``given`` (``--lmp``), else $SHEARBAND_LMP, else the environment's
    ``lmp`` (beside sys.executable), else ``lmp`` on PATH.  A name without a slash is looked up
    on PATH (e.g. the ``lmp`` of a cluster's ``module load lammps``); one that is not there is a
    ParameterError naming where it came from."""
    for value, where in ((given, "--lmp"), (os.environ.get(LMP_ENV) or None, LMP_ENV)):
        if value is None:
            continue
        found = shutil.which(value)   # a path (relative or absolute) or a name on PATH
        if not found:
            raise ParameterError(where, value, "must be an executable LAMMPS: a path, or a name on PATH")
        return str(Path(found).absolute())
    return find_executable("lmp")


#: The words of a launcher that give its number of ranks (srun -n 4, mpirun -np 4, --ntasks=4).
_RANK_FLAGS = ("-n", "-np", "--np", "--ntasks")


def ranks_asked(np_: int, launcher: list[str]) -> int:
    """The ranks a launch command asks for: the number after its last -n, -np or --ntasks (or
    in ``--ntasks=N``), else ``np_``."""
    n = None
    for k, w in enumerate(launcher):
        flag, eq, val = w.partition("=")
        if flag in _RANK_FLAGS:
            val = val if eq else (launcher[k + 1] if k + 1 < len(launcher) else "")
            n = int(val) if val.isdigit() else n
    return n if n is not None else np_


_GRID = re.compile(r"^\s*(\d+) by (\d+) by (\d+) MPI processor grid", re.M)


def processor_grids(folder: Path) -> list[tuple[int, int, int]]:
    """The MPI processor grids ("R by S by T MPI processor grid") in log.lammps: one per LAMMPS
    process that wrote it (two one-rank runs of the same deck write two)."""
    return [tuple(int(g) for g in m.groups()) for m in _GRID.finditer(_read_log(folder))]


def check_ranks(folder: Path, asked: int, launcher: list[str]) -> bool:
    """A RankError unless every processor grid in log.lammps has ``asked`` ranks: a launcher
    that starts several independent one-rank runs (srun without the MPI plugin the MPI needs,
    e.g. ``srun --mpi=pmi2`` for MPICH) is found, not taken for an N-rank run.  Returns whether
    the log shows a grid yet."""
    grids = processor_grids(folder)
    if any(r * s * t != asked for r, s, t in grids):
        raise RankError(launcher, asked, grids, str(folder))
    return bool(grids)


def launch_command(np_: int, launcher: str | list[str] | None) -> list[str]:
    """The MPI launcher's command: ``launcher`` as given (a string is split as a shell would),
    else ``mpirun -np N``.  A launcher that is neither an executable path nor on PATH is a
    LaunchError (exit code 1), found before any work."""
    if launcher:
        cmd = shlex.split(launcher) if isinstance(launcher, str) else list(launcher)
        if not cmd:
            raise ParameterError("--launcher", launcher, "must name a command, e.g. 'srun -n 4'")
        if shutil.which(cmd[0]) is None:
            raise LaunchError(cmd, f"no such executable (the launcher {launcher!r}), neither a path nor on PATH")
        return cmd
    return [find_executable("mpirun"), "-np", str(np_)]


def start(cmd: list[str], folder: Path) -> subprocess.Popen:
    """Start ``cmd`` in ``folder`` in a session of its own, screen output (stdout and stderr) to
    a pipe; a launcher that cannot be started is a LaunchError."""
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    try:
        return subprocess.Popen(cmd, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
    except OSError as exc:
        raise LaunchError(cmd, exc.strerror or str(exc)) from None


# ---------------------------------------------------------------------------- screen output
class ScreenReader:
    """LAMMPS's screen output, read in the harness's own thread: keeps the tail (for error
    messages), notes the last thermo line of a step that is a multiple of ``every`` (a segment
    boundary), and returns from wait() as soon as LAMMPS writes.
    LAMMPS flushes its screen at each thermo line (thermo_modify flush yes); the thermo line of a
    segment's last step comes right after that step's rows of the tables."""

    def __init__(self, stream, sink=None, every: int = 0):
        self.fd = stream.fileno()
        self.every = every  # thermo lines of steps that are multiples of it are counted (0: none)
        self.step = -1  # the last such step seen
        os.set_blocking(self.fd, False)
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.fd, selectors.EVENT_READ)
        self.sink = sink
        self.buf = b""
        self.tail: deque[str] = deque(maxlen=60)
        self.eof = False

    def wait(self, timeout: float) -> bool:
        """Wait up to `timeout` s for output and read all there is (sets eof at the end);
        whether anything came."""
        if self.eof or not self.sel.select(timeout):
            return False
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
            if self.every:
                word = line.split(maxsplit=1)[:1]
                if word and word[0].isdigit() and int(word[0]) % self.every == 0:
                    self.step = max(self.step, int(word[0]))
            if self.sink:
                self.sink.write(line + "\n")
        return True

    def close(self) -> None:
        self.sel.close()


# ---------------------------------------------------------------------------- processes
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


def alive(pids) -> bool:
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
            if any(k in cmd for k in LAUNCHED):
                return True
    return False


def kill_processes(pids, sig=signal.SIGKILL) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def stop(proc: subprocess.Popen, known=()) -> None:
    """Stop a LAMMPS run and all its ranks: SIGTERM, then SIGKILL what is left."""
    if proc.poll() is None or alive(list(known)):
        pids = sorted(set(descendants(proc.pid)) | set(known))
        kill_processes([proc.pid] + pids, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        time.sleep(0.5)
        kill_processes([proc.pid] + pids, signal.SIGKILL)


def on_sigterm():
    """While LAMMPS runs, SIGTERM ends the harness as Ctrl-C does (LAMMPS is stopped, the state
    kept for a resume), instead of leaving the ranks waiting at the next segment boundary.
    Returns the handler to restore (None when not in the main thread, where it cannot be set)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    return signal.signal(signal.SIGTERM, handler)


# ---------------------------------------------------------------------------- the log
def _read_log(folder: Path) -> str:
    f = folder / "log.lammps"
    return f.read_text(errors="replace") if f.exists() else ""


def log_tail(folder: Path, reader: ScreenReader, n: int = 30, text: str | None = None) -> str:
    """The last ``n`` lines of log.lammps, then the screen's lines that they lack: the launcher's
    own words (which LAMMPS's log never holds) and ERROR lines; without a log, the last ``n``
    lines of the screen output (all there is of a launcher that failed before LAMMPS started)."""
    lines = (_read_log(folder) if text is None else text).splitlines()
    if lines:
        logged, last = set(lines), set(lines[-n:])
        extra = [ln for ln in reader.tail
                 if ln.strip() and (ln not in logged or ln.startswith("ERROR") and ln not in last)]
        return "\n".join(lines[-n:] + extra[-n:])
    return "\n".join(list(reader.tail)[-n:])


def log_has_done(folder: Path) -> bool:
    """Whether log.lammps has the deck's "SHEARBAND done" mark."""
    return "SHEARBAND done" in _read_log(folder)


def finished(folder: Path, reader: ScreenReader) -> tuple[bool, str]:
    """Whether the deck ran to its end (its "SHEARBAND done" mark), and the log's tail."""
    text = _read_log(folder)
    return "SHEARBAND done" in text, log_tail(folder, reader, text=text)


def lammps_version(folder: Path) -> str:
    for name in ["log.lammps"] + sorted(p.name for p in folder.glob("log.part*.lammps")):
        f = folder / name
        if f.exists():
            with f.open(errors="replace") as fh:
                first = fh.readline()
            if first.startswith("LAMMPS"):
                return first.strip()
    return "unknown"
