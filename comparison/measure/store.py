"""HDF5 files of profiles: the block sums (so files merge and re-derive exactly), the derived
profiles with standard errors, and attributes naming the scene, its hash and the versions.

The file is built in memory and written by :func:`theory.kit.files.atomic_write` (a temporary name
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

from theory.kit.errors import ProfilesFileError
from theory.kit.files import atomic_write, make_folder
from theory.kit.provenance import dataset_units, stress_sign, write_dataset, write_h5_attrs

FORMAT = "shearband-profiles/1"

#: The sign of every stress of comparison/measure/profiles.py (its sums and profiles): LAMMPS's, compressive
#: positive (datasets.toml's stress_sign).
STRESS_SIGN = stress_sign()

#: Units and meaning of each per-block sum (per bin where it has a bin axis), for the files (datasets.toml's
#: [sums]).
SUM_UNITS = dataset_units("sums")

#: Units and meaning of each profile (per bin; the tensors per bin and component), for the files
#: (datasets.toml's [quantities]); its standard error ``NAME_se`` has the same units.
QUANTITY_UNITS = dataset_units("quantities")


@contextlib.contextmanager
def hdf5_file(path):
    """An HDF5 file opened for writing in memory; when the block ends without an error its image
    is written to ``path`` by :func:`theory.kit.files.atomic_write` (nothing is written otherwise)."""
    import h5py

    image = io.BytesIO()
    with h5py.File(image, "w") as h5:
        yield h5
    atomic_write(path, image.getvalue())


def write_profiles(prof, path, attrs: dict, scene=None) -> Path:
    """:class:`~comparison.measure.profiles.Profiles` to HDF5, with the project's provenance attributes
    (theory.kit.provenance: versions, time, ``scene`` as JSON and ``scene_hash``) and ``attrs``."""

    path = Path(path)
    make_folder(path.parent)
    where = ("in the simulation's coordinates along the binning axis (settings: axis); in dem's runs the bottom "
             "wall's sphere centres lie at summary.json's y_wall_bottom and the theory's lower boundary at "
             "y_wall_bottom + 0.5 d")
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
        h5.attrs["units"] = "d, rho, p = 1 (LAMMPS units lj of dem's runs); each dataset's units attribute"
        h5.attrs["stress_sign"] = STRESS_SIGN
        write_dataset(h5, "edges", prof.edges, "d", f"edges of the bins, {where}")
        write_dataset(h5, "y", prof.y, "d", f"centres of the bins, {where}",
                      origin="the simulation's y = 0 (not the theory's lower boundary)")
        write_dataset(h5, "block_steps", prof.block_steps, "timestep", "first and last LAMMPS step of each block "
                      "of frames (the rows of the sums)")
        g = h5.create_group("sums")
        g.attrs["description"] = "per-block sums [block, bin, ...]: the profiles are their totals, divided once"
        for k, v in prof.sums.items():
            write_dataset(g, k, v, *SUM_UNITS[k])
        g = h5.create_group("profiles")
        for k in prof.SCALARS + ("sigma", "sigma_kin", "sigma_contact"):
            units, what = QUANTITY_UNITS[k]
            write_dataset(g, k, getattr(prof, k), units, what)
            write_dataset(g, k + "_se", prof.se(k), units, f"standard error of {k} (blocked over time): {what}")
    return path


def read_profiles(path) -> dict:
    """The arguments of :class:`~comparison.measure.profiles.Profiles` stored in ``path``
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
