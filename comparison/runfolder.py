"""A finished DEM run folder (the layout agreed with ``dem``; see dem/RUNFOLDER.md).

``RUN/summary.json`` is written last; a folder without it, or with ``complete`` not true, is
not a finished run and is refused.  Also read here: ``walls.dat`` (wall forces against time)
and ``chunks.dat`` (LAMMPS's own ``fix ave/chunk`` output of the run).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theory.scene import Scene

from .errors import RunFolderError


def _find(folder: Path, stem: str) -> Path | None:
    for name in (stem, stem + ".gz"):
        p = folder / name
        if p.is_file():
            return p
    return None


@dataclass
class RunFolder:
    path: Path
    summary: dict
    scene: Scene
    dump: Path
    contacts: Path | None
    walls: Path | None
    chunks: Path | None

    @classmethod
    def open(cls, path) -> "RunFolder":
        path = Path(path)
        if not path.is_dir():
            raise RunFolderError(path, "is not a folder")
        sfile = path / "summary.json"
        if not sfile.is_file():
            raise RunFolderError(path, "has no summary.json: not a finished run (dem writes it last)")
        try:
            summary = json.loads(sfile.read_text())
        except json.JSONDecodeError as exc:
            raise RunFolderError(path, f"summary.json is not valid JSON ({exc})") from None
        if summary.get("complete") is not True:
            raise RunFolderError(path, "summary.json does not say complete: true; the run did not finish")
        scene_file = path / "scene.toml"
        if not scene_file.is_file():
            raise RunFolderError(path, "has no scene.toml")
        scene = Scene.load(scene_file)
        if "scene_hash" in summary and summary["scene_hash"] != scene.hash:
            raise RunFolderError(path, "summary.json's scene_hash differs from the hash of scene.toml: the scene "
                                 "changed after the run (dem's rule: such a folder is not a finished run)")
        dump = _find(path, "production.dump")
        if dump is None:
            raise RunFolderError(path, "has no production.dump")
        return cls(path, summary, scene, dump, _find(path, "contacts.dump"), _find(path, "walls.dat"),
                   _find(path, "chunks.dat"))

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


def finite_float(x):
    """x as a finite float, or None (missing, not a number, inf or nan)."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------------- walls.dat
_ALIASES = {
    "step": ("step", "timestep"),
    "time": ("time", "t"),
    "gap": ("gap",),
    "fx_top": ("fx_top", "top_fx", "ftop_x", "fxtop"),
    "fy_top": ("fy_top", "top_fy", "ftop_y", "fytop"),
    "fx_bottom": ("fx_bottom", "bottom_fx", "fx_bot", "fbot_x", "fxbot", "fxbottom"),
    "fy_bottom": ("fy_bottom", "bottom_fy", "fy_bot", "fbot_y", "fybot", "fybottom"),
}


def read_table(path: Path):
    """A whitespace table whose last comment line (or first line) names the columns."""
    header = None
    rows = []
    with path.open() as fh:
        for line in fh:
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                header = s.lstrip("#").split()
                continue
            parts = s.split()
            try:
                rows.append([float(v) for v in parts])
            except ValueError:
                if header is None and not rows:
                    header = parts
                    continue
                raise RunFolderError(path, f"malformed line {s[:60]!r}") from None
    if header is None:
        raise RunFolderError(path, "has no header line naming the columns")
    names = [re.sub(r"^[vcf]_", "", h).lower() for h in header]
    data = np.array([r for r in rows if len(r) == len(names)], dtype=float).reshape(-1, len(names))
    return names, data


def read_walls(path: Path, area=None, t_min=None, t_max=None) -> dict:
    names, data = read_table(path)
    col = {}
    for key, options in _ALIASES.items():
        for o in options:
            if o in names:
                col[key] = data[:, names.index(o)]
                break
    missing = [k for k in ("fx_top", "fy_top") if k not in col]
    if missing:
        raise RunFolderError(path, f"has no column {missing[0]} (columns: {' '.join(names)})")
    t = col.get("time", col.get("step"))
    keep = np.ones(len(data), dtype=bool)
    if t is not None and t_min is not None:
        keep &= t >= t_min
    if t is not None and t_max is not None:
        keep &= t <= t_max
    out = {k: v[keep] for k, v in col.items()}
    out["area"] = area
    return out


# ---------------------------------------------------------------------- chunks.dat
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


def read_chunks(path: Path) -> dict:
    """LAMMPS ``fix ave/chunk`` output: per output step, one row per chunk.

    Returns ``steps`` (n_out,), ``coord`` (n_chunks,) and one (n_out, n_chunks) array per
    column (``density/number`` as ``n``, ``vx``, ``ncount``).
    """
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
