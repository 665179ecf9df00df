"""Provenance attached to every results file: software versions, time, and the scene."""

from __future__ import annotations

import datetime
import json
import platform
from importlib import metadata
from pathlib import Path

#: pyproject.toml of a source tree (the folder above the packages).
PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def shearband_version() -> str:
    """The version of shearband: the installed package's, else (a source tree that is not
    installed) the ``version`` of its pyproject.toml; ``unknown`` without either."""
    try:
        return metadata.version("shearband")
    except metadata.PackageNotFoundError:
        pass
    import tomllib

    try:
        return str(tomllib.loads(PYPROJECT.read_text())["project"]["version"])
    except (OSError, ValueError, KeyError):
        return "unknown"


def versions() -> dict:
    out = {"python": platform.python_version(), "shearband": shearband_version()}
    for pkg in ("numpy", "scipy", "h5py", "matplotlib", "MDAnalysis", "lammps"):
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
