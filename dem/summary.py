"""What every case's summary.json holds besides its measurements: the regime limit on the
overlaps and the provenance keys it ends with (resumes, the scene and its hash, the versions).

Each case has its summary function (its Case names it: dem/cases.py), taking (folder, scene,
plan, state) and returning the dict written to summary.json.
"""

from __future__ import annotations

import sys
from pathlib import Path

from dem.process import lammps_version
from theory.kit.provenance import shearband_version
from theory.kit.scene import Scene

#: Regime limits (the theory describes rigid, collisional, disordered flow between walls in contact).
OVERLAP_LIMIT = 0.01


def provenance(folder: Path, scene: Scene, state: dict) -> dict:
    """The keys that end every summary: resumes (and the tables that lost a block across one),
    the scene and its hash, the versions."""

    return {
        "resumed": state.get("resumed", 0),
        # {table: [restart steps]}: tables that lost the block across a resume from those steps
        "tables_resumed": state.get("tables_resumed", {}),
        "scene": scene.to_dict(),
        "scene_hash": scene.hash,
        "versions": {"shearband": shearband_version(), "lammps": lammps_version(folder), "python": sys.version.split()[0]},
    }
