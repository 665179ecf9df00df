"""What every case's summary.json holds besides its measurements: the regime limit on the
overlaps and the provenance keys it ends with (resumes, the scene and its hash, the versions).

Each case has its summary function (its Case names it: dem/cases.py), taking (folder, scene,
plan, state) and returning the dict written to summary.json.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from dem.process import lammps_version
from theory.kit.provenance import shearband_version
from theory.kit.scene import Scene

#: Regime limits (the theory describes rigid, collisional, disordered flow between walls in contact).
OVERLAP_LIMIT = 0.01
#: The overlap the regime is judged by: this quantile, over the production's diag rows, of the
#: largest overlap in the box at each row (in d).  The largest over the whole production is an
#: extreme that grows with the production's length and scatters from run to run: two runs of one
#: SS state point (mu = 0, I = 0.5) of 6 and 9.5 strains give 0.0155 and 0.0083, with quantiles
#: 0.0075 and 0.0074 (the overlaps table of python benchmarks/ss_repeat.py, docs/results/ss-repeat.md).
OVERLAP_QUANTILE = 0.99


def overlap_regime(row_max) -> dict:
    """The overlap entries of a summary's regime from the largest overlap of each diag row of the
    production: that largest over the production (``max_overlap``, reported), its
    OVERLAP_QUANTILE quantile (``overlap_p99``) and ``overlap_ok``, the quantile at most
    OVERLAP_LIMIT (False without rows)."""
    a = np.asarray(row_max, dtype=float)
    q = float(np.quantile(a, OVERLAP_QUANTILE)) if len(a) else math.nan
    return {"max_overlap": float(a.max()) if len(a) else math.nan, "overlap_p99": q,
            "overlap_quantile": OVERLAP_QUANTILE, "overlap_limit": OVERLAP_LIMIT, "overlap_ok": bool(q <= OVERLAP_LIMIT)}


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
