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
from theory.kit.provenance import write_dataset, write_h5_attrs

FORMAT = "shearband-profiles/1"

#: The sign of every stress of comparison/measure/profiles.py (its sums and profiles): LAMMPS's, compressive positive.
STRESS_SIGN = ("compressive positive (LAMMPS's compute pressure): sigma_ab = [sum m c_a c_b + sum r_a f_b] / V, "
               "r the branch vector from the second centre to the first, f the force on the first")

#: Units and meaning of each per-block sum (per bin where it has a bin axis), for the files.
SUM_UNITS = {
    "n_frames": ("1", "frames in the block"),
    "n_contact_frames": ("1", "frames in the block with a contact frame"),
    "vol_flow": ("d^3", "sum over frames of the volume of the flowing spheres inside the slab"),
    "vol_all": ("d^3", "sum over frames of the volume of all spheres (wall spheres too) inside the slab"),
    "count": ("1", "sum over frames of the number of flowing-sphere centres in the slab"),
    "vx_count": ("(p/rho)^1/2", "sum over those centres of their velocity along the flow"),
    "mass": ("rho d^3", "sum of w m, w the fraction of a flowing sphere's volume in the slab"),
    "mom": ("rho d^3 (p/rho)^1/2", "sum of w m v (x, y, z)"),
    "cmass": ("rho d^3", "sum of m over the flowing-sphere centres in the slab"),
    "cmom": ("rho d^3 (p/rho)^1/2", "sum of m v (x, y, z) over the flowing-sphere centres in the slab"),
    "cmy": ("rho d^4", "sum of m y over the flowing-sphere centres in the slab"),
    "kin": ("p d^3", "sum of w m c_a c_b (3 x 3), c the velocity about the local mean velocity; " + STRESS_SIGN),
    "contact": ("p d^3", "sum over contacts of r_a f_b (3 x 3) times the fraction of the branch vector inside "
                         "the slab; " + STRESS_SIGN),
    "outside": ("d^3", "sum over frames of the volume of the flowing spheres outside the bins"),
    "sphere_volume": ("d^3", "sum over frames of the volume of all spheres, from their radii"),
    "chunk_count": ("1", "sum over frames of the number of flowing-sphere centres in each bin of the chunk "
                         "edges (meta: chunk_edges)"),
    "chunk_vx": ("(p/rho)^1/2", "sum over those centres of their velocity along the flow"),
}

#: Units and meaning of each profile (per bin; the tensors per bin and component), for the files;
#: its standard error ``NAME_se`` has the same units.
QUANTITY_UNITS = {
    "nu": ("1", "volume fraction of the flowing spheres (exact sphere-slab volumes)"),
    "nu_all": ("1", "volume fraction of all spheres (wall spheres too)"),
    "n": ("d^-3", "number density of the flowing-sphere centres"),
    "vx_count": ("(p/rho)^1/2", "mean velocity along the flow of the flowing-sphere centres in the bin "
                                "(what LAMMPS's fix ave/chunk gives)"),
    "u": ("(p/rho)^1/2", "mean velocity along the flow, mass-weighted by the volume in the slab"),
    "T": ("p/rho", "granular temperature: a third of the mean square velocity about the local mean velocity"),
    "sqrtT": ("(p/rho)^1/2", "square root of the granular temperature T"),
    "sigma_xy": ("p", "shear stress sigma[y, x], the x-traction on planes of constant y, kinetic plus contact; "
                      "negative when the top wall moves at +U, the theory's s is -sigma_xy; " + STRESS_SIGN),
    "sigma_yy": ("p", "normal stress sigma[y, y] on planes of constant y, kinetic plus contact, the pressure p "
                      "of the theory; " + STRESS_SIGN),
    "sigma": ("p", "stress tensor [bin, a, b], kinetic plus contact; " + STRESS_SIGN),
    "sigma_kin": ("p", "kinetic part of the stress tensor [bin, a, b], sum w m c_a c_b / V; " + STRESS_SIGN),
    "sigma_contact": ("p", "contact part of the stress tensor [bin, a, b], sum r_a f_b / V (NaN without contact "
                           "frames); " + STRESS_SIGN),
}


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
