"""Reading LAMMPS dumps of spheres.

Per-atom dumps (``dump custom``) are read through MDAnalysis's
:class:`~MDAnalysis.coordinates.LAMMPS.DumpReader`, with three corrections for what it assumes:

* **Box origin.**  DumpReader shifts every position by the box's lower bound (``ts.positions
  -= (xlo, ylo, zlo)``) and keeps no record of the bound.  We tap the file object it reads from
  (:class:`_Tap`), capture each frame's ``ITEM: BOX BOUNDS`` lines and give positions back in
  the simulation's own frame, where the wall heights of ``summary.json`` are measured.
* **Precision.**  MDAnalysis's Timestep stores float32 (about 7 digits); the dumps are written
  at ``%20.15g``.  We ask DumpReader for the coordinate and velocity columns as *additional
  columns*, which it keeps at float64, and use those.
* **Masses and radii.**  Without a topology MDAnalysis guesses masses from atom types; we never
  use guessed masses: ``mass`` and ``radius`` (or ``diameter``) come from the dump's columns,
  or, for a bare dump without them, from the diameter and density that the caller (or the
  run's scene: d = rho = 1) supplies.

Scaled (``xs``), unwrapped (``xu``) and scaled-unwrapped (``xsu``) coordinates are converted to
wrapped positions in the box; any column order and any extra columns are fine; ``.gz`` files
are read as they are.  The time of a frame is ``step * dt`` with the ``dt`` given (the dump
stores only the step); without one, ``Frame.time`` is None.

Contact dumps (``dump local``, which MDAnalysis does not read) are read by
:func:`iter_contacts`.  It and :class:`FastDump` (per-atom dumps without MDAnalysis) take their
frames from :mod:`dem.dumps`, the project's one parser of LAMMPS text dumps, and give them
meaning here.

A truncated or malformed file raises :class:`~theory.kit.errors.DumpError` naming the file and
the frame.
"""

from __future__ import annotations

import gzip
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from dem.dumps import READ_ERRORS, open_text, read_frames, unreadable
from theory.kit.errors import DumpError, ParameterError

#: Coordinate conventions, in the order MDAnalysis tries them.
CONVENTIONS = {
    "unscaled": ("x", "y", "z"),
    "scaled": ("xs", "ys", "zs"),
    "unwrapped": ("xu", "yu", "zu"),
    "scaled_unwrapped": ("xsu", "ysu", "zsu"),
}
VELOCITY = ("vx", "vy", "vz")
SPIN = ("omegax", "omegay", "omegaz")


@dataclass
class Frame:
    """One frame of a per-atom dump, in the simulation's own coordinates (float64).

    index: 0-based frame index in its file; step: LAMMPS timestep; time: step*dt or None;
    lo, hi: box bounds (3,); periodic: (3,) bools from the boundary flags; ids, types (int);
    radius, mass, pos (N,3), vel (N,3); omega (N,3) angular velocities when the dump has
    ``omegax omegay omegaz``, else None.
    """

    index: int
    step: int
    time: float | None
    lo: np.ndarray
    hi: np.ndarray
    periodic: np.ndarray
    ids: np.ndarray
    types: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray | None = None

    @property
    def length(self) -> np.ndarray:
        return self.hi - self.lo

    @property
    def n_atoms(self) -> int:
        return len(self.ids)


def _header_lines(path: Path) -> list[str]:
    """The first nine lines of a dump (one frame's header), or a DumpError naming the file."""
    try:
        with open_text(path) as fh:
            return [fh.readline() for _ in range(9)]
    except READ_ERRORS as exc:
        raise DumpError(path, None, unreadable(exc)) from None


def read_header(path: Path) -> dict:
    """The first frame's header: step, number of atoms, box flags, triclinic, column names."""
    lines = _header_lines(path)
    if not lines[0].startswith("ITEM: TIMESTEP"):
        raise DumpError(path, 0, f"is not a LAMMPS per-atom dump (first line {lines[0].strip()[:40]!r}, "
                        "expected 'ITEM: TIMESTEP')")
    if not lines[2].startswith("ITEM: NUMBER OF ATOMS"):
        raise DumpError(path, 0, f"is not a per-atom dump (line 3 is {lines[2].strip()[:40]!r}; a dump "
                        "local has 'NUMBER OF ENTRIES')")
    try:
        step = int(lines[1])
        n_atoms = int(lines[3])
    except ValueError:
        raise DumpError(path, 0, "malformed header (timestep or number of atoms is not an integer)") from None
    box = lines[4].split()
    if len(box) < 3 or box[1] != "BOX":
        raise DumpError(path, 0, f"malformed header (expected 'ITEM: BOX BOUNDS', got {lines[4].strip()[:40]!r})")
    triclinic = "xy" in box
    if not lines[8].startswith("ITEM: ATOMS"):
        raise DumpError(path, 0, f"malformed header (expected 'ITEM: ATOMS ...', got {lines[8].strip()[:40]!r})")
    columns = lines[8].split()[2:]
    try:
        bounds = [(float(ln.split()[0]), float(ln.split()[1])) for ln in lines[5:8]]
    except (ValueError, IndexError):
        raise DumpError(path, 0, "malformed header (a box bound is not a pair of numbers)") from None
    return {"step": step, "n_atoms": n_atoms, "flags": box[3:6], "triclinic": triclinic, "columns": columns,
            "bounds": bounds}


class _Tap:
    """A file object that remembers the last TIMESTEP and BOX BOUNDS lines read through it."""

    __slots__ = ("_f", "_pending", "_what", "step_line", "box_header", "box_lines")

    def __init__(self, f):
        self._f = f
        self._pending = 0
        self._what = ""
        self.step_line = ""
        self.box_header = ""
        self.box_lines = []

    def readline(self):
        line = self._f.readline()
        if self._pending:
            self._pending -= 1
            if self._what == "step":
                self.step_line = line
            else:
                self.box_lines.append(line)
        elif line.startswith("ITEM: "):
            if line.startswith("ITEM: TIMESTEP"):
                self._what, self._pending, self.step_line = "step", 1, ""
            elif line.startswith("ITEM: BOX"):
                self._what, self._pending, self.box_header, self.box_lines = "box", 3, line, []
        return line

    def __getattr__(self, name):
        return getattr(self._f, name)


def _tapped_reader_class():
    import logging

    # MDAnalysis logs warnings about optional modules (netCDF4, ...) on import: not ours to show
    mda_log = logging.getLogger("MDAnalysis")
    level = mda_log.level
    mda_log.setLevel(logging.ERROR)
    try:
        from MDAnalysis.coordinates.LAMMPS import DumpReader
    finally:
        mda_log.setLevel(level)

    class _TappedDumpReader(DumpReader):
        format = []  # not registered with MDAnalysis's format guessing

        def _reopen(self):
            super()._reopen()
            self._file = _Tap(self._file)

    return _TappedDumpReader


_READER_CLASS = None


class LammpsDump:
    """A LAMMPS ``dump custom`` file of spheres; iterate it for :class:`Frame` objects.

    Parameters are checked here, before any frame is read: the file must carry ids,
    coordinates in some convention and velocities; a dump without ``radius``/``diameter`` needs
    ``diameter``, one without ``mass`` needs ``density`` (the mass is then
    ``density * pi d^3 / 6``).  ``dt`` is the LAMMPS time step (``Frame.time = step * dt``).
    """

    def __init__(self, path, *, dt: float | None = None, diameter: float | None = None,
                 density: float | None = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise ParameterError("dump", str(path), "file not found")
        if dt is not None and not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ParameterError("dt", dt, "must be a finite number > 0")
        if diameter is not None and not (math.isfinite(diameter) and diameter > 0):
            raise ParameterError("diameter", diameter, "must be a finite number > 0")
        if density is not None and not (math.isfinite(density) and density > 0):
            raise ParameterError("density", density, "must be a finite number > 0")
        self.dt = None if dt is None else float(dt)
        self.diameter = diameter
        self.density = density
        head = read_header(self.path)
        if head["triclinic"]:
            raise DumpError(self.path, 0, "triclinic boxes are not supported (plane shear uses an orthogonal box)")
        cols = head["columns"]
        self.columns = cols
        self.first_step = head["step"]
        self.n_atoms = head["n_atoms"]
        self.bounds = head["bounds"]   # (lo, hi) of the first frame's box along x, y, z
        self.convention = next((name for name, c in CONVENTIONS.items() if all(x in cols for x in c)), None)
        if self.convention is None:
            raise DumpError(self.path, 0, "no coordinate columns (need x y z, xs ys zs, xu yu zu or xsu ysu zsu)")
        if not all(v in cols for v in VELOCITY):
            raise DumpError(self.path, 0, "no velocity columns vx vy vz")
        if "id" not in cols:
            raise DumpError(self.path, 0, "no id column (frames must be matched atom by atom)")
        if "radius" in cols:
            self._size = "radius"
        elif "diameter" in cols:
            self._size = "diameter"
        elif diameter is not None:
            self._size = None
        else:
            raise ParameterError("diameter", None, f"{self.path.name} has no radius or diameter column: "
                                 "give the sphere diameter (a run folder's scene gives d = 1)")
        if "mass" not in cols and density is None:
            raise ParameterError("density", None, f"{self.path.name} has no mass column: give the particle "
                                 "density (a run folder's scene gives rho = 1)")
        wanted = ["id", *CONVENTIONS[self.convention], *VELOCITY]
        wanted += [c for c in ("type", "radius", "diameter", "mass") if c in cols]
        self.has_spin = all(c in cols for c in SPIN)
        if self.has_spin:
            wanted += list(SPIN)
        self._wanted = wanted
        self._n_frames = None

    def __repr__(self):
        return f"LammpsDump({str(self.path)!r}, dt={self.dt!r})"

    def _reader(self):
        global _READER_CLASS
        if _READER_CLASS is None:
            _READER_CLASS = _tapped_reader_class()
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return _READER_CLASS(str(self.path), additional_columns=list(self._wanted),
                                 dt=1.0 if self.dt is None else self.dt)

    def __iter__(self) -> Iterator[Frame]:
        try:
            reader = self._reader()
        except DumpError:
            raise
        except READ_ERRORS as exc:
            raise DumpError(self.path, None, unreadable(exc)) from None
        except Exception as exc:  # MDAnalysis raises ValueError, IndexError, ... on bad input
            raise DumpError(self.path, 0, f"malformed frame ({type(exc).__name__}: {exc})") from None
        try:
            yield from self._frames(reader)
        except READ_ERRORS as exc:      # MDAnalysis's scan of the frames, or the read after the last
            raise DumpError(self.path, None, unreadable(exc)) from None
        finally:
            reader.close()

    def _frames(self, reader) -> Iterator[Frame]:
        n = reader.n_frames
        self._n_frames = n
        for frame in range(n):
            try:
                ts = reader[frame] if frame == 0 else reader.next()
            except StopIteration:
                raise DumpError(self.path, frame, "ends early (truncated)") from None
            except DumpError:
                raise
            except Exception as exc:
                step = _int_or_none(reader._file.step_line)
                if isinstance(exc, READ_ERRORS):
                    raise DumpError(self.path, frame, unreadable(exc), step) from None
                why = "truncated" if isinstance(exc, (ValueError, IndexError)) else "malformed"
                raise DumpError(self.path, frame, f"{why} frame ({type(exc).__name__}: {exc})", step) from None
            yield self._frame(reader, ts, frame)
        # MDAnalysis counts frames as whole blocks of lines and drops a partial last one
        # without a word: whatever follows the last whole frame is a truncated frame
        rest = reader._file.readline()
        if rest.strip():
            raise DumpError(self.path, n, "truncated (the file ends inside this frame)",
                            _int_or_none(reader._file.readline()) if rest.startswith("ITEM: TIMESTEP") else None)

    @property
    def n_frames(self) -> int:
        if self._n_frames is None:
            r = self._reader()
            try:
                self._n_frames = r.n_frames
            finally:
                r.close()
        return self._n_frames

    def _frame(self, reader, ts, index) -> Frame:
        tap = reader._file
        step = int(ts.data["step"])
        try:
            bounds = np.array([[float(v) for v in line.split()[:2]] for line in tap.box_lines])
            if bounds.shape != (3, 2):
                raise ValueError
        except ValueError:
            raise DumpError(self.path, index, "malformed BOX BOUNDS", step) from None
        return self._assemble(index, step, bounds, tap.box_header.split()[3:6], ts.data)

    def _assemble(self, index, step, bounds, flags, d) -> Frame:
        periodic = np.array([f == "pp" for f in flags] + [False] * (3 - len(flags)))
        lo, hi = bounds[:, 0].copy(), bounds[:, 1].copy()
        L = hi - lo
        cx, cy, cz = CONVENTIONS[self.convention]
        raw = np.column_stack([d[cx], d[cy], d[cz]]).astype(float)
        if self.convention.startswith("scaled"):
            pos = lo + raw * L
        else:
            pos = raw
        # wrap periodic dimensions into [lo, hi): unwrapped columns and the few atoms LAMMPS
        # writes a hair outside the box
        for k in range(3):
            if periodic[k]:
                pos[:, k] = lo[k] + np.mod(pos[:, k] - lo[k], L[k])
        vel = np.column_stack([d["vx"], d["vy"], d["vz"]]).astype(float)
        ids = d["id"].astype(np.int64)
        types = d["type"].astype(np.int64) if "type" in d else np.ones(len(ids), dtype=np.int64)
        if self._size == "radius":
            radius = np.array(d["radius"], dtype=float)
        elif self._size == "diameter":
            radius = 0.5 * np.array(d["diameter"], dtype=float)
        else:
            radius = np.full(len(ids), 0.5 * self.diameter)
        if "mass" in d:
            mass = np.array(d["mass"], dtype=float)
        else:
            mass = self.density * (4.0 / 3.0) * math.pi * radius**3
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(radius > 0) and np.all(mass > 0)):
            raise DumpError(self.path, index, "non-finite positions or velocities, or a radius or mass <= 0", step)
        time = None if self.dt is None else step * self.dt
        omega = np.column_stack([d[c] for c in SPIN]).astype(float) if self.has_spin else None
        return Frame(index, step, time, lo, hi, periodic, ids, types, radius, mass, pos, vel, omega)


def count_frames(path) -> int:
    """Number of ``ITEM: TIMESTEP`` lines (frames begun) in a dump, by a fast byte scan."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    n, tail = 0, b""
    key = b"ITEM: TIMESTEP"
    try:
        with opener(path, "rb") as fh:
            while True:
                chunk = fh.read(1 << 22)
                if not chunk:
                    return n
                buf = tail + chunk
                n += buf.count(key) - tail.count(key)
                tail = buf[-(len(key) - 1):]  # a key split across chunks is counted once, in the next buf
    except READ_ERRORS as exc:
        raise DumpError(path, None, unreadable(exc)) from None


def _int_or_none(text):
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


# ---------------------------------------------------------------------- dump local (contacts)
@dataclass
class ContactFrame:
    """One frame of a contact dump: ids of the pair, force on the first from the second,
    and the branch vector (first centre minus second) when the dump carries it; ``parts``
    holds the normal and tangential forces apart when the dump gives them apart."""

    index: int
    step: int
    id1: np.ndarray
    id2: np.ndarray
    force: np.ndarray
    branch: np.ndarray | None
    parts: tuple | None = None


_ID1 = ("id1", "patom1", "atom1", "i")
_ID2 = ("id2", "patom2", "atom2", "j")
_F = ("fx", "fy", "fz")
_FN = ("fnx", "fny", "fnz")
_FT = ("ftx", "fty", "ftz")
_BRANCH = (("dx", "dy", "dz"), ("bx", "by", "bz"))
_GENERIC = re.compile(r"^[cfv]_\w+(\[\d+\])?$")


def contact_columns(path: Path, names: list[str]) -> dict:
    """Map the columns of a contact dump to their meaning.

    Named columns (``dump_modify colname``): ``id1 id2`` and either ``fx fy fz`` (total force)
    or ``fnx fny fnz`` plus ``ftx fty ftz`` (normal and tangential parts, summed; ``fn_x`` and
    the like too), and optionally the branch vector ``dx dy dz`` or ``bx by bz`` (first centre
    minus second, minimum image).  Unnamed columns (``c_ID[k]``) follow the
    run-folder contract: id1 id2 fx fy fz [dx dy dz].
    """
    low = [n.lower().replace("_", "") for n in names]     # fn_x and fnx alike

    def find(options):
        return next((low.index(o) for o in options if o in low), None)

    i1, i2 = find(_ID1), find(_ID2)
    if i1 is not None and i2 is not None:
        spec = {"id1": i1, "id2": i2}
        if all(c in low for c in _F):
            spec["force"] = [[low.index(c) for c in _F]]
        elif all(c in low for c in _FN) and all(c in low for c in _FT):
            spec["force"] = [[low.index(c) for c in _FN], [low.index(c) for c in _FT]]
        else:
            raise DumpError(path, 0, f"contact dump columns {names} name no force (fx fy fz, or fnx.. and ftx..)")
        spec["branch"] = next(([low.index(c) for c in b] for b in _BRANCH if all(c in low for c in b)), None)
        return spec
    if all(_GENERIC.match(n) for n in names) and len(names) in (5, 8):
        return {"id1": 0, "id2": 1, "force": [[2, 3, 4]], "branch": [5, 6, 7] if len(names) == 8 else None}
    raise DumpError(path, 0, f"cannot tell the meaning of the contact dump columns {names}: name them with "
                    "dump_modify colname (id1 id2 fx fy fz [dx dy dz])")


def check_contact_header(path: Path) -> dict:
    """Check the first frame's header of a contact dump (before any work); returns the column map."""
    lines = _header_lines(path)
    if not lines[0].startswith("ITEM: TIMESTEP") or not lines[2].startswith("ITEM: NUMBER OF ENTRIES") \
            or not lines[8].startswith("ITEM: ENTRIES"):
        raise DumpError(path, 0, "is not a LAMMPS dump local (expected ITEM: TIMESTEP, NUMBER OF ENTRIES, "
                        "BOX BOUNDS, ENTRIES)")
    return contact_columns(path, lines[8].split()[2:])


def iter_contacts(path) -> Iterator[ContactFrame]:
    """Frames of a LAMMPS ``dump local`` file of contacts (see :func:`contact_columns`)."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("contacts", str(path), "file not found")
    spec = names = None
    with open_text(path) as fh:
        for raw in read_frames(fh, path, kind="local"):
            index, step, data = raw.index, raw.step, raw.rows
            if spec is None:
                names = raw.columns
                spec = contact_columns(path, names)
            elif raw.columns != names:
                raise DumpError(path, index, f"the columns changed from {names} to {raw.columns}", step)
            force = sum(data[:, cols] for cols in spec["force"])
            if not isinstance(force, np.ndarray):
                force = np.zeros((0, 3))
            branch = data[:, spec["branch"]] if spec["branch"] is not None else None
            if not np.all(np.isfinite(data)):
                raise DumpError(path, index, "non-finite numbers", step)
            parts = tuple(data[:, cols] for cols in spec["force"]) if len(spec["force"]) == 2 else None
            yield ContactFrame(index, step, data[:, spec["id1"]].astype(np.int64),
                               data[:, spec["id2"]].astype(np.int64), force, branch, parts)


class FastDump(LammpsDump):
    """The same frames as :class:`LammpsDump`, parsed with numpy instead of MDAnalysis.

    MDAnalysis's DumpReader parses atom lines one at a time in Python (about 10^5
    particle-frames per second here); this reads a frame's atom block in one ``numpy`` call,
    several times faster, for runs whose dumps come faster than that.  Same checks, same
    errors; the test suite holds it to MDAnalysis's frames to round-off.
    """

    def __iter__(self) -> Iterator[Frame]:
        cols = self.columns
        idx = {c: cols.index(c) for c in self._wanted}
        with open_text(self.path) as fh:
            for raw in read_frames(fh, self.path):
                problem = None
                if len(raw.rows) != self.n_atoms:
                    problem = f"number of atoms changed from {self.n_atoms} to {len(raw.rows)}"
                elif raw.triclinic:
                    problem = "expected an orthogonal 'ITEM: BOX BOUNDS'"
                elif raw.columns != cols:
                    problem = "the columns changed"
                if problem:
                    raise DumpError(self.path, raw.index, f"truncated or malformed frame ({problem})", raw.step)
                data = raw.rows[np.argsort(raw.rows[:, idx["id"]], kind="stable")]
                d = {c: data[:, j] for c, j in idx.items()}
                yield self._assemble(raw.index, raw.step, raw.bounds, raw.box_words[:3], d)


READERS = {"mdanalysis": LammpsDump, "numpy": FastDump}
