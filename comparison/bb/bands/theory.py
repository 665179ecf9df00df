"""The theory's band thickness at hold-up H: the BB -> BE transition's numbers and the band
definitions applied to the theory's own profile (two BE bands at U/2 on the bed of the split
branch where it exists, else the BB solution)."""

from __future__ import annotations

import math

import numpy as np

from comparison.bb.bands.measure import CENTRE, RATE_FRACTION, SMOOTH, band_widths
from theory import solve
from theory.kit.errors import ParameterError
from theory.transition import transition


def theory_bands(H, Us, *, psi, e, epsilon, nu_s, rate_fraction=RATE_FRACTION, smooth=SMOOTH,
                 centre=CENTRE) -> dict:
    """The theory at hold-up H for each U: the BB -> BE transition's numbers, and the four band
    definitions applied to the theory's own profile (two BE bands at U/2 and the bed of the split
    branch where it exists, else the BB solution)."""

    Us = [float(u) for u in Us]
    mat = dict(psi=psi, e=e, epsilon=epsilon, nu_s=nu_s)
    tr = transition(H, np.asarray(Us), **mat)
    full = transition(H, **mat)                  # its own U grid (0.05 to 10): U_split, U_fill, U_ri
    rows = []
    for i, U in enumerate(Us):
        bb = solve("BB", U, H=H, **mat)
        be = solve("BE", U / 2, **mat)
        bed = float(tr.bed_thickness[i])
        row = {"U": U, "bb_stress_ratio": bb.stress_ratio if bb.converged else math.nan,
               "bb_delta": bb.thickness if bb.converged else math.nan,
               "bb_centre_nu": float(tr.bb_centre[i]),
               "be_band": be.thickness if be.converged else math.nan,
               "be_stress_ratio": be.stress_ratio if be.converged else math.nan,
               "bed": bed, "split": bool(be.converged and math.isfinite(bed) and bed >= 0
                                         and math.isfinite(tr.bb_centre[i]) and tr.bb_centre[i] > tr.nu_bed)}
        prof = composite_profile(be, bed, U) if row["split"] else (bb_profile(bb) if bb.converged else None)
        if prof is not None:
            yy, uu, nn, dd = prof
            row["profile"] = {"y": yy.tolist(), "u_over_U": (uu / U).tolist(), "nu": nn.tolist(), "delta": dd}
            try:
                w = band_widths(yy, uu, nn, dd, nu_bed=tr.nu_bed, rate_fraction=rate_fraction, smooth=smooth,
                                centre=min(centre, 0.49 * dd))
                row["definitions"] = dict(w["band"])
                row["definitions"].update({f"half_{k}": w["sheared"][k] / 2 for k in ("participation",
                                                                                         "above_fraction")})
                row["nu_centre"], row["rate_ratio"] = w["nu_centre"], w["rate_ratio"]
            except ParameterError:
                row["definitions"] = {}
        rows.append(row)
    return {"H": H, "U_split": full.U_split, "U_fill": full.U_fill, "U_ri": full.U_ri, "plateau": full.plateau,
            "nu_bed": tr.nu_bed, "rows": rows}


def composite_profile(be, bed, U, n=400):
    """The split BB flow: BE band (bumpy wall at 0, sheared at U/2), bed of thickness ``bed`` at
    U/2 and nu at the band's bed value, the mirrored band.  Returns y, u, nu, delta."""
    db = be.thickness
    s = np.linspace(0.0, db, n)
    p = be.profile(db - s)                 # BE: bed at y = 0, bumpy wall at y = db
    u_lo = U / 2 - p["u"]                  # bottom wall at rest, bed moving at U/2
    nu_lo = p["nu"]
    nu_bed = float(be.profile([0.0])["nu"][0])
    yb = np.linspace(db, db + bed, max(2, int(bed / 0.05)))[1:-1] if bed > 0 else np.empty(0)
    y = np.concatenate([s, yb, db + bed + s[1:]])
    u = np.concatenate([u_lo, np.full(len(yb), U / 2), U / 2 + p["u"][::-1][1:]])
    nu = np.concatenate([nu_lo, np.full(len(yb), nu_bed), nu_lo[::-1][1:]])
    return y, u, nu, 2 * db + bed


def bb_profile(bb, n=800):
    y = np.linspace(0.0, bb.thickness, n)
    p = bb.profile(y)
    return y, p["u"], p["nu"], bb.thickness
