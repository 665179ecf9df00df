"""Tiny LAMMPS-format dumps written from arrays: for the tests and benchmarks/bench_extract.py.

The files look like LAMMPS's own (``ITEM:`` headers, ``%20.15g`` numbers), so they go through
exactly the reading path of real dumps.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np

DEFAULT_COLUMNS = ("id", "type", "radius", "mass", "x", "y", "z", "vx", "vy", "vz")


def _open(path: Path):
    return gzip.open(path, "wt") if path.suffix == ".gz" else path.open("w")


def _header(fh, step, item: str, n: int, flags: str, lo, hi, names):
    """A frame's ``ITEM:`` lines: timestep, the count of ``item`` (ATOMS or ENTRIES), box, column names."""
    fh.write(f"ITEM: TIMESTEP\n{int(step)}\nITEM: NUMBER OF {item}\n{n}\n")
    fh.write(f"ITEM: BOX BOUNDS {flags}\n")
    for c in range(3):
        fh.write(f"{lo[c]:.16e} {hi[c]:.16e}\n")
    fh.write(f"ITEM: {item} " + " ".join(names) + "\n")


def write_dump(path, frames, *, lo=(0, 0, 0), hi=(6, 10, 6), flags="pp ff pp", columns=DEFAULT_COLUMNS,
               extra=None):
    """Write a ``dump custom`` file.

    ``frames`` is a list of dicts with ``step``, ``pos`` (N,3), ``vel`` (N,3) and optionally
    ``ids``, ``types``, ``radius``, ``mass``, ``lo``, ``hi``.  ``columns`` picks the columns and
    their order: any of ``id type radius diameter mass`` and one coordinate set (``x y z``,
    ``xs ys zs``, ``xu yu zu``, ``xsu ysu zsu``), ``vx vy vz`` and the names of ``extra``
    (name -> per-atom value array or constant).
    """
    path = Path(path)
    with _open(path) as fh:
        for fr in frames:
            pos = np.asarray(fr["pos"], dtype=float)
            n = len(pos)
            flo = np.asarray(fr.get("lo", lo), dtype=float)
            fhi = np.asarray(fr.get("hi", hi), dtype=float)
            L = fhi - flo
            radius = np.broadcast_to(np.asarray(fr.get("radius", 0.5), dtype=float), (n,))
            cols = {
                "id": np.asarray(fr.get("ids", np.arange(1, n + 1))),
                "type": np.broadcast_to(np.asarray(fr.get("types", 1)), (n,)),
                "radius": radius,
                "diameter": 2 * radius,
                "mass": np.broadcast_to(np.asarray(fr.get("mass", np.pi / 6 * (2 * radius) ** 3), dtype=float), (n,)),
                "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
                "xu": pos[:, 0], "yu": pos[:, 1], "zu": pos[:, 2],
                "vx": np.asarray(fr["vel"])[:, 0], "vy": np.asarray(fr["vel"])[:, 1], "vz": np.asarray(fr["vel"])[:, 2],
            }
            for k, c in zip("xyz", range(3)):
                cols[f"{k}s"] = (pos[:, c] - flo[c]) / L[c]
                cols[f"{k}su"] = cols[f"{k}s"]
            for name, value in (extra or {}).items():
                cols[name] = np.broadcast_to(np.asarray(value), (n,))
            _header(fh, fr["step"], "ATOMS", n, flags, flo, fhi, columns)
            order = fr.get("order", np.arange(n))
            for i in order:
                fh.write(" ".join(_fmt(cols[c][i], c) for c in columns) + "\n")


def _fmt(v, name):
    if name in ("id", "type"):
        return str(int(v))
    return f"{float(v):.15g}"


def write_contacts(path, frames, *, lo=(0, 0, 0), hi=(6, 10, 6), flags="pp ff pp",
                   names=("id1", "id2", "fx", "fy", "fz")):
    """Write a ``dump local`` of contacts; ``frames``: dicts with ``step`` and ``rows`` (n, ncol)."""
    path = Path(path)
    with _open(path) as fh:
        for fr in frames:
            rows = np.asarray(fr["rows"], dtype=float).reshape(-1, len(names))
            _header(fh, fr["step"], "ENTRIES", len(rows), flags, lo, hi, names)
            for r in rows:
                fh.write(" ".join(f"{int(v)}" if k < 2 else f"{v:.15g}" for k, v in enumerate(r)) + "\n")
