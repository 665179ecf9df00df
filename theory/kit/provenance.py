"""Provenance attached to every results file: software versions, time, and the scene.

Each dataset of a results file says its units and meaning (:func:`write_dataset`); those of the
datasets the harness writes by name are one schema, ``datasets.toml`` beside this module, read
by :func:`dataset_units`.
"""

from __future__ import annotations

import datetime
import functools
import json
import platform
import tomllib
from importlib import metadata
from pathlib import Path

#: pyproject.toml of a source tree (the folder above the packages).
PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"

#: The schema of the results files' datasets: ``[table]`` of ``name = [units, description]``.
DATASETS = Path(__file__).with_name("datasets.toml")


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


@functools.cache
def _datasets() -> dict:
    """datasets.toml, read once: its ``stress_sign`` and each table as name -> (units,
    description), every ``{stress_sign}`` of a description replaced by the stress_sign."""
    with DATASETS.open("rb") as fh:
        schema = tomllib.load(fh)
    sign = schema.pop("stress_sign")
    tables = {table: {name: (units, what.replace("{stress_sign}", sign)) for name, (units, what) in rows.items()}
              for table, rows in schema.items()}
    return {"stress_sign": sign, "tables": tables}


def dataset_units(table: str) -> dict[str, tuple[str, str]]:
    """name -> (units, description) of each dataset of ``table`` of datasets.toml (``sums``,
    ``quantities``, ``solution``, ``paper``, ``figure``), the arguments of :func:`write_dataset`
    after the data."""
    return dict(_datasets()["tables"][table])


def stress_sign() -> str:
    """The sign convention of the harness's stresses (datasets.toml's ``stress_sign``): the
    ``stress_sign`` attribute of the files that hold stresses."""
    return _datasets()["stress_sign"]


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
