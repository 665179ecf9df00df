"""Provenance attached to every results file: software versions, time, and the scene."""

from __future__ import annotations

import datetime
import json
import platform
from importlib import metadata


def versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("shearband", "numpy", "scipy", "h5py", "matplotlib", "MDAnalysis", "lammps"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


def write_h5_attrs(h5obj, extra: dict | None = None, scene=None) -> None:
    """Attributes naming the software versions, the time and (if given) the scene and its hash."""
    h5obj.attrs["versions"] = json.dumps(versions())
    h5obj.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    if scene is not None:
        h5obj.attrs["scene"] = json.dumps(scene.to_dict(), sort_keys=True)
        h5obj.attrs["scene_hash"] = scene.hash
    for key, value in (extra or {}).items():
        h5obj.attrs[key] = value
