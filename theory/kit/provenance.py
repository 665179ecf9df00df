"""Provenance attached to every results file: software versions, time, and the scene."""

from __future__ import annotations

import datetime
import json
import platform
from importlib import metadata
from pathlib import Path

#: pyproject.toml of a source tree (the folder above the packages).
PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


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


def write_dataset(group, name: str, data, units: str, description: str, **attrs):
    """``group[name] = data`` with its ``units`` and ``description`` attributes (and ``attrs``):
    the one way the harness writes a dataset into a results file.  Units are those of the
    harness, d, rho, p = 1 (``1`` for a pure number, ``text`` for strings)."""
    if not (units and description):
        raise ValueError(f"dataset {name!r}: units and description must both be given")
    ds = group.create_dataset(name, data=data)
    ds.attrs["units"] = units
    ds.attrs["description"] = description
    for key, value in attrs.items():
        ds.attrs[key] = value
    return ds
