"""The DEM run folder: its layout, its tables, and cutting it back for a resume.

One class, :class:`RunFolder`, for both sides: the harness (``dem.run``) asks whether a folder
is finished (``complete``) and where to resume (``restarts``); the comparison opens a finished
one (``RunFolder.open``, which refuses anything else with a :class:`~theory.kit.errors.RunFolderError`
naming what is missing) and reads its summary and tables.  The layout is described in
dem/RUNFOLDER.md.  ``summary.json`` is written last: a folder without a valid one is not a
finished run.

Tables are read by :func:`read_table`, by the column names of the file's own header (the last
comment line before the rows, LAMMPS's ``title2``); there is no other naming.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import time
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from theory.kit.errors import ParameterError, RunFolderError
from theory.kit.files import atomic_write
from theory.kit.numfmt import finite as finite_float
from theory.kit.scene import Scene

SUMMARY = "summary.json"
STATE = "state.json"
CONTROL = "control.in"
PHASES = "phases.txt"
WALLS_COLUMNS = ["step", "time", "gap", "Ftop_x", "Ftop_y", "Ftop_z", "Fbot_x", "Fbot_y", "Fbot_z",
                 "y_wall_bottom", "y_wall_top", "vtop_x", "vtop_y"]
DIAG_COLUMNS = ["step", "time", "ke_flow", "max_overlap", "clear_bottom", "clear_top"]
#: The run's outputs that a resume cuts back to its restart, and a fresh start removes.
TABLES = ("walls.dat", "diag.dat", "chunks.dat")
DUMPS = ("production.dump", "contacts.dump")
#: walls.dat's columns under the names the comparison's momentum balance uses
#: (forces of the flowing spheres on each wall).
TRACTIONS = {"step": "step", "time": "time", "gap": "gap", "fx_top": "Ftop_x", "fy_top": "Ftop_y",
             "fx_bottom": "Fbot_x", "fy_bottom": "Fbot_y"}


# ---------------------------------------------------------------------------- tables
def parse_rows(lines, ncol: int) -> list[list[float]]:
    """The numeric rows of ``ncol`` numbers among ``lines``; comments, blank lines and a line
    being written (another count, or not numbers) are skipped."""
    rows = []
    for line in lines:
        if line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) != ncol:
            continue
        try:
            rows.append([float(x) for x in parts])
        except ValueError:
            continue
    return rows


def table_header(path: Path) -> list[str]:
    """The column names of a table the project writes: its last comment line before the rows."""
    header: list[str] = []
    with Path(path).open() as fh:
        for line in fh:
            if line.startswith("#"):
                header = line[1:].split()
            elif line.strip():
                break
    return header


def read_table(path, columns: list[str] | None = None) -> np.ndarray:
    """Rows of a fix ave/time table (walls.dat, diag.dat), shape (n, len(columns)).

    ``columns`` are names of the file's header (all of them, in the file's order, when None); a
    name the header lacks is a RunFolderError.  A missing file has no rows."""
    path = Path(path)
    if not path.exists():
        return np.empty((0, len(columns or ())))
    header = table_header(path)
    if not header:
        raise RunFolderError(path, "has no header line naming the columns")
    missing = [c for c in (columns or ()) if c not in header]
    if missing:
        raise RunFolderError(path, f"has no column {missing[0]} (columns: {' '.join(header)})")
    text = path.read_text()
    try:  # numpy's parser (in C) for a whole table; the careful one for a table being written
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # a table with no rows yet
            data = np.loadtxt(io.StringIO(text), comments="#", ndmin=2)
        if data.size and data.shape[1] != len(header):
            raise ValueError
    except ValueError:
        data = np.array(parse_rows(text.splitlines(), len(header)))
    data = data.reshape(-1, len(header))
    if columns is None or list(columns) == header:
        return data
    return data[:, [header.index(c) for c in columns]]


def read_columns(path) -> dict[str, np.ndarray]:
    """A table as {column name: values}, by the names of its header."""
    path = Path(path)
    names = table_header(path)
    data = read_table(path)
    return {n: data[:, k] for k, n in enumerate(names)}


def read_walls(path, area=None, t_min=None, t_max=None) -> dict:
    """walls.dat's step, time, gap and wall forces (under :data:`TRACTIONS`' names) for the rows
    with t_min <= time <= t_max; ``area`` is passed on."""
    path = Path(path)
    header = table_header(path) if path.exists() else []
    keys = [k for k, c in TRACTIONS.items() if c in header]
    data = read_table(path, [TRACTIONS[k] for k in keys])
    for need in ("fx_top", "fy_top"):
        if need not in keys:
            raise RunFolderError(path, f"has no column {TRACTIONS[need]} (columns: {' '.join(header)})")
    col = {k: data[:, j] for j, k in enumerate(keys)}
    t = col.get("time", col.get("step"))
    keep = np.ones(len(data), dtype=bool)
    if t is not None and t_min is not None:
        keep &= t >= t_min
    if t is not None and t_max is not None:
        keep &= t <= t_max
    out = {k: v[keep] for k, v in col.items()}
    out["area"] = area
    return out


_RESTART_LINE = re.compile(r"^\s*SHEARBAND restart (\d+) (\w+)([^\n]*)", re.MULTILINE)
_MARK = re.compile(r"SHEARBAND (phase (\w+)|done) step (\d+) time (\S+)")
_NUMBER = re.compile(r"[-+]?(?:nan|inf|(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)", re.IGNORECASE)


def _numbers(line: str, ncol: int, path: Path, lineno: int) -> list[float]:
    """The numbers of a row; splits numbers that a format without a leading space ran together
    (``0.11-0.0005``), and refuses a row whose count is still wrong."""
    parts = line.split()
    if len(parts) != ncol:
        parts = _NUMBER.findall(line)
    if len(parts) != ncol:
        raise RunFolderError(path, f"line {lineno}: expected {ncol} numbers, found {len(parts)} (write the file "
                                   "with format \" %20.15g\", leading space, so columns cannot run together)")
    return [float(v) for v in parts]


def read_chunks(path) -> dict:
    """LAMMPS ``fix ave/chunk`` output (chunks.dat): per output step, one row per chunk.

    Returns ``steps`` (n_out,), ``coord`` (n_chunks,) and one (n_out, n_chunks) array per
    column (``density/number`` as ``n``, ``vx``, ``ncount``).
    """
    path = Path(path)
    header = []
    blocks = []
    with path.open() as fh:
        lines = fh.readlines()
    i = 0
    while i < len(lines) and lines[i].startswith("#"):
        header.append(lines[i].lstrip("#").split())
        i += 1
    if len(header) < 3:
        raise RunFolderError(path, "is not fix ave/chunk output (expected three comment lines)")
    names = [h.lower() for h in header[2]]
    steps = []
    while i < len(lines):
        head = lines[i].split()
        if not head or lines[i].startswith("#"):   # a resumed run appends a new header
            i += 1
            continue
        try:
            step, nch = int(head[0]), int(head[1])
            if i + nch >= len(lines):
                raise IndexError
            rows = np.array([_numbers(lines[i + 1 + k], len(names), path, i + 2 + k) for k in range(nch)])
        except (ValueError, IndexError):
            raise RunFolderError(path, f"truncated or malformed block at line {i + 1}") from None
        steps.append(step)
        blocks.append(rows)
        i += 1 + nch
    if not blocks:
        raise RunFolderError(path, "holds no averages")
    arr = np.stack(blocks)
    out = {"steps": np.array(steps), "names": names}
    for j, n in enumerate(names):
        key = {"density/number": "n", "coord1": "coord"}.get(n, n)
        out[key] = arr[:, :, j]
    out["coord"] = out["coord"][0]
    return out


class TableTail:
    """The rows appended to a table since the last call (complete lines only), for a table that
    LAMMPS is writing (the file is kept open while it is read: LAMMPS only appends)."""

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.ncol = Path(path), len(columns)
        self._fh = None
        self._rest = b""
        self._array = np.empty((0, self.ncol))

    def update(self) -> np.ndarray:
        """All the rows so far (only the new bytes are read and parsed)."""
        try:
            if self._fh is None:
                self._fh = open(self.path, "rb")  # noqa: SIM115 - open while LAMMPS writes
            chunk = self._rest + self._fh.read()
        except OSError:
            return self._array
        end = chunk.rfind(b"\n") + 1
        self._rest = chunk[end:]
        rows = parse_rows(chunk[:end].decode(errors="replace").splitlines(), self.ncol)
        if rows:
            self._array = np.concatenate([self._array, np.array(rows)])
        return self._array

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


# ---------------------------------------------------------------------------- phases, state
def read_phases(path: Path) -> list[tuple[str, int, float]]:
    """The phase marks the deck appends to phases.txt: (phase or "done", step, time)."""
    out = []
    try:
        text = Path(path).read_text()
    except OSError:
        return out
    for line in text.splitlines():
        m = _MARK.match(line.strip())
        if m:
            out.append((m.group(2) or "done", int(m.group(3)), float(m.group(4))))
    return out


def read_state(folder: Path) -> dict:
    """The harness's state.json ({} when there is none or it is unreadable)."""
    try:
        return json.loads((Path(folder) / STATE).read_text())
    except (OSError, ValueError):
        return {}


def write_state(folder: Path, state: dict) -> None:
    atomic_write(Path(folder) / STATE, json.dumps(state) + "\n", fsync=False)


def run_clock(state: dict):
    """A function that sets state's ``wall_time_s`` and ``harness_cpu_s`` to what they were when
    it was made plus the time spent since.  Called before every write of state.json, so a run
    killed outright (SIGKILL) still counts its time up to its last boundary when resumed."""
    wall0, cpu0 = state.get("wall_time_s", 0.0), state.get("harness_cpu_s", 0.0)
    t_start, c_start = time.monotonic(), time.process_time()

    def clock():
        state["wall_time_s"] = wall0 + (time.monotonic() - t_start)
        state["harness_cpu_s"] = cpu0 + (time.process_time() - c_start)
    return clock


def rotate_log(folder: Path) -> None:
    """Keep the log.lammps of an interrupted run as the next free log.partK.lammps."""
    folder = Path(folder)
    if (folder / "log.lammps").exists():
        k = 1
        while (folder / f"log.part{k}.lammps").exists():
            k += 1
        os.replace(folder / "log.lammps", folder / f"log.part{k}.lammps")


# ---------------------------------------------------------------------------- resume truncation
def tidy_table(path: Path, last_step: int | None = None) -> None:
    """A fix ave/time or ave/chunk file as one uninterrupted run writes it: its first header,
    then its rows (ave/chunk: blocks) in increasing step, none after `last_step` (None: no
    limit).  A resumed run appends a header of its own (also to a table that has no row yet),
    and a fix ave/time of Nrepeat 1 writes the row of the restart's step again at its set-up:
    those go (the first row of a step is the one of the run that went through that step)."""
    path = Path(path)
    if not path.exists():
        return
    text = path.read_text()
    out, skip, last, rows = [], False, None, False
    for line in text.splitlines(keepends=True):
        if line.startswith("#"):
            if not rows and line not in out:  # a header before any row is appended once
                out.append(line)
            continue
        parts = line.split()
        if not parts:
            continue
        if not line.startswith(" "):  # an ave/time row, or the head of an ave/chunk block (step nchunks total)
            rows = True
            try:
                step = int(float(parts[0]))
            except ValueError:  # a line cut short by a kill
                skip = True
                continue
            skip = (last is not None and step <= last) or (last_step is not None and step > last_step)
            if not skip:
                last = step
        if not skip:
            out.append(line)
    tidy = "".join(out)
    if tidy != text:
        atomic_write(path, tidy)


def truncate_table(path: Path, last_step: int) -> None:
    """Drop the rows of a fix ave/time or ave/chunk file written after last_step (and what a
    resumed run wrote twice: :func:`tidy_table`)."""
    tidy_table(path, last_step)


def truncate_dump(path: Path, last_step: int, keep_last: bool = True) -> None:
    """Drop the frames of a dump after last_step, and the one at last_step unless `keep_last`
    (a run resumed in production does not write the frame of its restart's step again; one
    resumed before production writes it when production starts there)."""
    if not path.exists():
        return

    def kept(step):
        return step is not None and (step < last_step or (keep_last and step == last_step))

    keep = []
    with path.open() as fh:
        frame: list[str] = []
        step = None
        for line in fh:
            if line.startswith("ITEM: TIMESTEP"):
                if frame and kept(step):
                    keep.append("".join(frame))
                frame, step = [line], None
                continue
            if step is None and frame and frame[-1].startswith("ITEM: TIMESTEP"):
                step = int(line.split()[0])
            frame.append(line)
        if frame and kept(step):
            keep.append("".join(frame))
    atomic_write(path, "".join(keep))


def truncate_phases(path: Path, last_step: int) -> None:
    """Drop the marks from last_step on: the marks of the phases entered at last_step come after
    its restart file, and the resumed invocation prints them again.  The lines kept are kept as
    they are."""
    path = Path(path)
    if path.exists():
        keep = [ln for ln in path.read_text().splitlines(keepends=True)
                if (m := _MARK.match(ln.strip())) and int(m.group(3)) < last_step]
        atomic_write(path, "".join(keep))


def truncate_restarts(folder: Path, last_step: int) -> None:
    """Drop the restart index lines and files after last_step (the resumed run writes them again)."""
    folder = Path(folder) / "restart"
    index = folder / "index.txt"
    if index.exists():
        lines = index.read_text().splitlines(keepends=True)
        keep = [ln for ln in lines if not ((m := _RESTART_LINE.match(ln)) and int(m.group(1)) > last_step)]
        if keep != lines:
            atomic_write(index, "".join(keep))
    for f in folder.glob("step.*.restart"):
        try:
            if int(f.name.split(".")[1]) > last_step:
                f.unlink(missing_ok=True)
        except ValueError:
            pass


def _find(folder: Path, stem: str) -> Path | None:
    for name in (stem, stem + ".gz"):
        p = folder / name
        if p.is_file():
            return p
    return None


# ---------------------------------------------------------------------------- the folder
class Restart(NamedTuple):
    """A complete restart file: its step, the phase of the segment it ends, its path, and the
    state the deck carries beside it in the index (``NAME=VALUE``, given back to a run resumed
    from it as ``-var NAME VALUE``)."""
    step: int
    phase: str
    path: Path
    carry: dict


class _OutputFile:
    """A RunFolder attribute: the path of one of LAMMPS's outputs in the folder, plain or
    gzipped, or None when it is not there."""

    def __init__(self, name: str):
        self.name = name

    def __get__(self, rf, owner=None):
        return self if rf is None else _find(rf.path, self.name)


class RunFolder:
    """A DEM run folder.  ``complete`` only when summary.json says so and its scene_hash is
    that of scene.toml (dem always writes it; a summary written by another tool without one is
    taken as it is); ``problem()`` says why not.  ``RunFolder.open(path)`` returns a
    finished folder or raises a RunFolderError naming what is missing."""

    def __init__(self, path):
        self.path = Path(path)
        self._summary: dict | None = None

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r}, complete={self.complete})"

    @classmethod
    def open(cls, path) -> "RunFolder":
        """A finished run folder, with its production.dump (the comparison's input)."""
        rf = cls(path)
        rf.summary  # noqa: B018 - raises when it is not finished
        if rf.dump is None:
            raise RunFolderError(rf.path, "has no production.dump")
        return rf

    def problem(self) -> str | None:
        """Why the folder is not a finished run, or None when it is."""
        if self._summary is not None:
            return None
        if not self.path.is_dir():
            return "is not a folder"
        sfile = self.path / SUMMARY
        if not sfile.is_file():
            return "has no summary.json: not a finished run (dem writes it last)"
        try:
            summary = json.loads(sfile.read_text())
        except (OSError, ValueError) as exc:
            return f"summary.json is not valid JSON ({exc})"
        if not isinstance(summary, dict) or summary.get("complete") is not True:
            return "summary.json does not say complete: true; the run did not finish"
        try:
            scene = self.scene
        except RunFolderError as exc:
            return exc.problem
        if summary.get("scene_hash", scene.hash) != scene.hash:  # (a summary of another tool may lack it)
            return ("summary.json's scene_hash differs from the hash of scene.toml: the scene changed after the "
                    "run (such a folder is not a finished run)")
        self._summary = summary
        return None

    @property
    def complete(self) -> bool:
        return self.problem() is None

    @property
    def summary(self) -> dict:
        problem = self.problem()
        if problem is not None:
            raise RunFolderError(self.path, problem)
        return self._summary

    @property
    def scene(self) -> Scene:
        if not (self.path / "scene.toml").is_file():
            raise RunFolderError(self.path, "has no scene.toml")
        try:
            return Scene.load(self.path / "scene.toml")
        except (ParameterError, OSError, ValueError) as exc:
            raise RunFolderError(self.path, f"no readable scene.toml ({exc})") from None

    # ---------------------------------------------------------------- files (plain or .gz; None when absent)
    dump = _OutputFile("production.dump")
    contacts = _OutputFile("contacts.dump")
    walls = _OutputFile("walls.dat")
    chunks = _OutputFile("chunks.dat")

    def table(self, name: str = "walls.dat") -> dict[str, np.ndarray]:
        """walls.dat or diag.dat as {column: values} (empty columns while nothing is written)."""
        columns = {"walls.dat": WALLS_COLUMNS, "diag.dat": DIAG_COLUMNS}[name]
        a = read_table(self.path / name, columns)
        return {c: a[:, k] for k, c in enumerate(columns)}

    def restarts(self) -> list[Restart]:
        """Complete restart files, oldest first (:class:`Restart`).  A file is complete once
        the deck has listed it in restart/index.txt (after LAMMPS wrote it) and while it is there;
        one read of the index and one listing of the folder, whatever the length of the run."""
        folder = self.path / "restart"
        try:
            text = (folder / "index.txt").read_text()
            present = {e.name for e in os.scandir(folder)}
        except OSError:
            return []
        return [Restart(int(step), phase, folder / name, dict(kv.split("=", 1) for kv in rest.split() if "=" in kv))
                for step, phase, rest in _RESTART_LINE.findall(text) if (name := f"step.{step}.restart") in present]

    def prune_restarts(self, keep: int = 2) -> None:
        """Delete all but the newest `keep` complete restart files."""
        for r in self.restarts()[:-keep]:
            r.path.unlink(missing_ok=True)

    def truncate(self, step: int, phase: str, tables=TABLES, dumps=DUMPS) -> None:
        """Cut the outputs back to the restart at `step`, of a segment of `phase`: what a run
        resumed from there writes again (table rows after it, dump frames after it, and the one
        at it unless the restart is of production; the phase marks from it; the restart files
        after it; the temporary file of a write the kill cut short); the tables and dumps of
        case BB unless named."""
        for tmp in self.path.glob(".*.tmp-*"):  # a file being written when the run was killed
            tmp.unlink(missing_ok=True)
        truncate_phases(self.path / PHASES, step)
        truncate_restarts(self.path, step)
        for name in tables:
            truncate_table(self.path / name, step)
        for name in dumps:
            truncate_dump(self.path / name, step, keep_last=phase == "prod")

    def tidy(self, tables=TABLES) -> None:
        """After a resumed run: each table as one uninterrupted run writes it (:func:`tidy_table`)."""
        for name in tables:
            tidy_table(self.path / name)

    def clear(self, tables=TABLES, dumps=DUMPS) -> None:
        """Remove what a run wrote (outputs, logs, marks, state, summary, restart files) before a
        fresh start; the deck and scene.toml stay."""
        for name in (*tables, *dumps, "log.lammps", PHASES, SUMMARY, STATE, CONTROL):
            (self.path / name).unlink(missing_ok=True)
        for f in self.path.glob("log.part*.lammps"):
            f.unlink()
        shutil.rmtree(self.path / "restart", ignore_errors=True)

    # ---------------------------------------------------------------- what a bare dump lacks
    @property
    def dt(self) -> float | None:
        return finite_float(self.summary.get("dt"))

    @property
    def t_steady(self) -> float | None:
        return finite_float(self.summary.get("t_steady"))

    @property
    def y_walls(self) -> tuple[float | None, float | None]:
        """Mean centre heights of the bottom and top wall spheres (top level of summary.json,
        or inside its ``gap`` entry, as dem writes them)."""
        gap = self.summary.get("gap") if isinstance(self.summary.get("gap"), dict) else {}
        out = []
        for key in ("y_wall_bottom", "y_wall_top"):
            v = self.summary.get(key, gap.get(key))
            out.append(finite_float(v.get("mean") if isinstance(v, dict) else v))
        return out[0], out[1]

    def stress_ratio(self) -> tuple[float, float]:
        sr = self.summary.get("stress_ratio", {})
        return finite_float(sr.get("mean")), finite_float(sr.get("se"))

    def wall_tractions(self, t_min=None, t_max=None) -> dict:
        if self.walls is None:
            raise RunFolderError(self.path, "has no walls.dat")
        return read_walls(self.walls, area=finite_float(self.summary.get("wall_area")) or
                          (self.scene.dem.wall_area if self.scene.dem else None), t_min=t_min, t_max=t_max)
