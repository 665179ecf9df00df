"""HDF5 files of profiles: the block sums (so files merge and re-derive exactly), the derived
profiles with standard errors, and attributes naming the scene, its hash and the versions.

The file is built in memory and written by :func:`theory.fileio.atomic_write` (a temporary name
in the destination's folder, renamed when whole): h5py never writes to the disk, so a full disk
or a folder that is not writable ends in one FileWriteError, with nothing left behind, before
h5py could see a failed write.

Written to a temporary name in the same folder and renamed, so a half-written file never
looks complete.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np

from theory.fileio import atomic_write, make_folder

from .errors import ProfilesFileError

FORMAT = "shearband-profiles/1"


@contextlib.contextmanager
def hdf5_file(path):
    """An HDF5 file opened for writing in memory; when the block ends without an error its image
    is written to ``path`` by :func:`theory.fileio.atomic_write` (nothing is written otherwise)."""
    import h5py

    image = io.BytesIO()
    with h5py.File(image, "w") as h5:
        yield h5
    atomic_write(path, image.getvalue())


def write_profiles(prof, path, attrs: dict, scene=None) -> Path:
    """:class:`~comparison.profiles.Profiles` to HDF5, with the project's provenance attributes
    (theory.provenance: versions, time, ``scene`` as JSON and ``scene_hash``) and ``attrs``."""
    from theory.provenance import write_h5_attrs

    path = Path(path)
    make_folder(path.parent)
    with hdf5_file(path) as h5:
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
        for k in prof.SCALARS:
            g[k] = getattr(prof, k)
            g[k + "_se"] = prof.se(k)
        for k in ("sigma", "sigma_kin", "sigma_contact"):
            g[k] = getattr(prof, k)
            g[k + "_se"] = prof.se(k)
    return path


def read_profiles(path) -> dict:
    """The arguments of :class:`~comparison.profiles.Profiles` stored in ``path``
    (``Profiles.from_hdf5`` builds the object)."""
    import h5py

    path = Path(path)
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise ProfilesFileError(path, None, f"is not a readable HDF5 file ({exc})") from None
    with h5:
        if h5.attrs.get("format") != FORMAT:
            raise ProfilesFileError(path, None, f"is not a profiles file (format {h5.attrs.get('format')!r}, expected {FORMAT})")
        sums = {k: np.array(v) for k, v in h5["sums"].items()}
        return {"edges": np.array(h5["edges"]), "area": float(h5.attrs["area"]), "sums": sums,
                "block_steps": np.array(h5["block_steps"]), "settings": json.loads(h5.attrs["settings"]),
                "meta": json.loads(h5.attrs["meta"])}


def read_attrs(path) -> dict:
    import h5py

    with h5py.File(path, "r") as h5:
        return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in h5.attrs.items()}
