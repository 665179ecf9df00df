"""LAMMPS text dumps, parsed in one place: the frames of ``dump custom`` (spheres) and of
``dump local`` (contacts), plain or gzip-compressed.

A frame is a header of nine lines and a block of rows::

    ITEM: TIMESTEP                          ITEM: BOX BOUNDS [xy xz yz] flags
    step                                    three lines: lo hi [tilt]
    ITEM: NUMBER OF ATOMS (or ENTRIES)      ITEM: ATOMS (or ENTRIES) column names
    n                                       n rows

:func:`frames` (or :func:`read_frames` on a stream already open) yields each as a
:class:`DumpFrame`, its rows parsed as float64 by one numpy call a frame; what the columns
mean is the reader's: :mod:`comparison.measure.reader` (profiles: MDAnalysis's reader or this one,
contacts), :mod:`dem.ss.frames` and :mod:`dem.order` (the harness's own sums).  A frame that
is cut or malformed, or a file that cannot be read, is a :class:`~theory.kit.errors.DumpError` naming
the file, the frame and its step.
"""

from __future__ import annotations

import gzip
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theory.kit.errors import DumpError

#: What reading a damaged or cut file raises (gzip: EOFError for a cut stream, zlib.error or
#: BadGzipFile, an OSError, for damaged bytes).
READ_ERRORS = (OSError, EOFError, zlib.error, UnicodeDecodeError)
#: The header lines of the count and of the rows, by kind of dump.
ITEMS = {"atoms": ("ITEM: NUMBER OF ATOMS", "ITEM: ATOMS"), "local": ("ITEM: NUMBER OF ENTRIES", "ITEM: ENTRIES")}


def open_text(path: Path):
    """The file as text, uncompressed on the fly when its name ends in .gz."""
    if path.suffix == ".gz":
        return gzip.open(path, "rt")
    return path.open("r")


def unreadable(exc) -> str:
    """What a read error means, in the words of a DumpError."""
    if isinstance(exc, (EOFError, zlib.error, gzip.BadGzipFile)):
        name = "zlib.error" if isinstance(exc, zlib.error) else type(exc).__name__
        return f"the compressed file is cut or damaged ({name}: {exc})"
    return f"cannot be read ({type(exc).__name__}: {exc})"


@dataclass
class DumpFrame:
    """One frame as written: ``index`` (0-based in its file; None for a frame of a file read
    from the middle), the LAMMPS ``step``, ``box_words`` (the words after ``ITEM: BOX BOUNDS``:
    the tilt names of a triclinic box, then the boundary flags), ``bounds`` (3 x 2, or 3 x 3
    with the tilt factors), the ``columns`` and the ``rows`` (n x len(columns), float64)."""

    index: int | None
    step: int
    box_words: list[str]
    bounds: np.ndarray
    columns: list[str]
    rows: np.ndarray

    @property
    def triclinic(self) -> bool:
        return "xy" in self.box_words

    def by_column(self) -> dict[str, np.ndarray]:
        """The rows as one array a column, by name."""
        return {c: self.rows[:, k] for k, c in enumerate(self.columns)}


def read_frames(fh, path, kind: str = "atoms", first_index: int | None = 0) -> Iterator[DumpFrame]:
    """The frames of an open text stream `fh` of the dump `path` (named in errors), from its
    current line, which starts a frame, to its end; `kind` "atoms" (``dump custom``) or
    "local" (``dump local``)."""
    count_item, rows_item = ITEMS[kind]
    index = first_index
    while True:
        step = None
        try:
            line = fh.readline()
            if not line:
                return
            if not line.startswith("ITEM: TIMESTEP"):
                raise ValueError(f"expected 'ITEM: TIMESTEP', got {line.strip()[:40]!r}")
            step = int(fh.readline())
            count = fh.readline()
            if not count.startswith(count_item):
                raise ValueError(f"expected {count_item!r}, got {count.strip()[:40]!r}")
            n = int(fh.readline())
            box = fh.readline()
            if not box.startswith("ITEM: BOX BOUNDS"):
                raise ValueError(f"expected 'ITEM: BOX BOUNDS', got {box.strip()[:40]!r}")
            bounds = np.array([fh.readline().split() for _ in range(3)], dtype=float)
            if bounds.shape[1:] not in ((2,), (3,)):
                raise ValueError("malformed BOX BOUNDS")
            head = fh.readline()
            if not head.startswith(rows_item):
                raise ValueError(f"expected {rows_item!r}, got {head.strip()[:40]!r}")
            columns = head.split()[2:]
            rows = np.array("".join(fh.readline() for _ in range(n)).split(), dtype=float)
            if rows.size != n * len(columns):
                raise ValueError(f"expected {n} rows of {len(columns)} columns, found {rows.size} numbers")
        except READ_ERRORS as exc:
            raise DumpError(path, index, unreadable(exc), step) from None
        except (ValueError, IndexError) as exc:
            raise DumpError(path, index, f"truncated or malformed frame ({exc})", step) from None
        yield DumpFrame(index, step, box.split()[3:], bounds, columns, rows.reshape(n, len(columns)))
        if index is not None:
            index += 1


def frames(path, kind: str = "atoms") -> Iterator[DumpFrame]:
    """The frames of the dump file `path` (see :func:`read_frames`)."""
    path = Path(path)
    try:
        fh = open_text(path)
    except READ_ERRORS as exc:
        raise DumpError(path, None, unreadable(exc)) from None
    with fh:
        yield from read_frames(fh, path, kind)


def box(frame: DumpFrame) -> dict:
    """The simulation box of a frame, orthogonal or triclinic: origin, edges, tilt xy, volume
    (LAMMPS writes a triclinic box as its bounding box: xlo_bound = xlo + min(0, xy, xz,
    xy + xz), and likewise)."""
    rows = frame.bounds.tolist()
    xy, xz, yz = (r[2] for r in rows) if len(rows[0]) > 2 else (0.0, 0.0, 0.0)
    xlo = rows[0][0] - min(0.0, xy, xz, xy + xz)
    xhi = rows[0][1] - max(0.0, xy, xz, xy + xz)
    ylo = rows[1][0] - min(0.0, yz)
    yhi = rows[1][1] - max(0.0, yz)
    zlo, zhi = rows[2][0], rows[2][1]
    return {"xlo": xlo, "ylo": ylo, "zlo": zlo, "lx": xhi - xlo, "ly": yhi - ylo, "lz": zhi - zlo, "xy": xy,
            "volume": (xhi - xlo) * (yhi - ylo) * (zhi - zlo)}
