"""HDF5 files of profiles: the block sums (so files merge and re-derive exactly), the derived
profiles with standard errors, and attributes naming the scene, its hash and the versions.

Written to a temporary name in the same folder and renamed, so a half-written file never
looks complete.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from theory.fileio import atomic_path, make_folder

from .errors import ShearbandError
from .profiles import SCALARS, Profiles

FORMAT = "shearband-profiles/1"


class StoreError(ShearbandError, ValueError):
    def __init__(self, path, problem):
        self.path, self.problem = str(path), problem
        super().__init__(self.path, problem)

    def __str__(self):
        return f"{self.path}: {self.problem}"


def write_profiles(prof: Profiles, path, attrs: dict, scene=None) -> Path:
    """Profiles to HDF5, with the project's provenance attributes (theory.provenance: versions,
    time, ``scene`` as JSON and ``scene_hash``) and ``attrs``."""
    import h5py

    from theory.provenance import write_h5_attrs

    path = Path(path)
    make_folder(path.parent)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as h5:
            write_h5_attrs(h5, scene=scene)
            h5.attrs["format"] = FORMAT
            h5.attrs["settings"] = json.dumps(prof.settings, sort_keys=True)
            h5.attrs["meta"] = json.dumps(prof.meta, sort_keys=True, default=str)
            h5.attrs["area"] = prof.area
            h5.attrs["bin_width"] = prof.bin_width
            h5.attrs["n_frames"] = prof.n_frames
            h5.attrs["n_blocks"] = prof.n_blocks
            for key, value in attrs.items():
                h5.attrs[key] = value if isinstance(value, (int, float, str)) else json.dumps(value, default=str)
            h5["edges"] = prof.edges
            h5["y"] = prof.y
            h5["block_steps"] = prof.block_steps
            g = h5.create_group("sums")
            for k, v in prof.sums.items():
                g[k] = v
            g = h5.create_group("profiles")
            for k in SCALARS:
                g[k] = getattr(prof, k)
                g[k + "_se"] = prof.se(k)
            for k in ("sigma", "sigma_kin", "sigma_contact"):
                g[k] = getattr(prof, k)
                g[k + "_se"] = prof.se(k)
    return path


def read_profiles(path) -> Profiles:
    import h5py

    path = Path(path)
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise StoreError(path, f"is not a readable HDF5 file ({exc})") from None
    with h5:
        if h5.attrs.get("format") != FORMAT:
            raise StoreError(path, f"is not a profiles file (format {h5.attrs.get('format')!r}, expected {FORMAT})")
        sums = {k: np.array(v) for k, v in h5["sums"].items()}
        return Profiles(np.array(h5["edges"]), float(h5.attrs["area"]), sums, np.array(h5["block_steps"]),
                        json.loads(h5.attrs["settings"]), json.loads(h5.attrs["meta"]))


def read_attrs(path) -> dict:
    import h5py

    with h5py.File(path, "r") as h5:
        return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in h5.attrs.items()}
