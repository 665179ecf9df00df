"""Band thickness of BB flows with (or without) a central erodible bed: ``shearband bands``.

At large hold-up and small U the theory splits a BB flow into a central erodible bed at
``nu_bed = 0.99 nu_s`` and two BE bands, each sheared at U/2 (the transition of Fig. 6,
:mod:`theory.transition`).  This module measures, in the binned DEM profiles of such runs,
how thick the sheared layer next to each wall is, by four definitions, and sets the result
beside the theory and the paper's stated BE slopes.

Frame: the theory's, ``y`` from the plane tangent to the bottom wall spheres (0) to the one
tangent to the top wall spheres (``delta``, the centre-plane gap less one diameter), as in
:mod:`comparison.bb.compare`.  ``u`` is the mean flow velocity, ``nu`` the volume fraction.

Definitions of the thickness ``b`` of the band at one wall (each is measured from the wall
towards the unsheared region; a profile sheared uniformly across the gap gives ``b = delta/2``
by every definition, so the two bands fill the gap; the unsheared region, the *plug*, need not
be central: the DEM may put it against one wall):

``rate``
    the local shear rate is the velocity difference over ``smooth`` (1 d) centred on y; from
    each wall the band ends where the rate first falls below ``rate_fraction`` (0.5) of its
    value at that wall (the rate over the first ``smooth``).  A wall whose own rate is below
    0.1 of the mean rate (gather's bed criterion) moves with the plug: it has no band.  The plug
    lies between the two band edges; none (both ``b = delta/2``) when they leave less than
    ``2 smooth`` between them.
``integral``
    ``b = 2 int_0^{y_p} (u_p - u)/(u_p - u_w) dy`` for the bottom band (mirrored for the top),
    with ``u_w`` the velocity of the flowing material at the wall plane, ``u_p`` the mean
    velocity of the plug and ``y_p`` its middle (without a plug: the mean over the central
    window and delta/2).  A linear band of thickness b next to a plug gives exactly b.
``u90``
    ``y90 / 0.9``, with ``y90`` the distance from the wall at which the velocity has changed by
    90 % of its jump ``u_p - u_w``; divided by 0.9 so that a linear band gives its thickness.
    (``integral`` and ``u90`` are not measured at a wall whose jump is below ``MIN_JUMP`` of
    the whole velocity difference: it moves with the plug.)  The band of a run is the mean of
    its two walls' bands, or the one band where a wall has none.
``nu``
    the dense region is the widest connected region (at least ``2 smooth``) where nu, as a
    running mean over ``smooth``, is at least ``nu_bed``; the band ends where it begins.  No
    such region: ``b = delta/2``.

Sheared width wherever the shear is (the DEM's shear zone can sit inside the gap, away from
both walls, and wander): ``participation`` = ``(int |du/dy| dy)^2 / int (du/dy)^2 dy`` with the
rate over ``smooth`` (the gap for uniform shear, ``b1 + b2`` for two linear bands, each edge
next to a plug adding ``smooth/6``), and ``above_fraction``, the total thickness where the rate
is at least ``rate_fraction`` of its largest value; ``centroid``, the height of the mean of
``(du/dy)^2``.  Half of either is set beside the theory's band at U/2 (two bands).

Also: the centre volume fraction (mean over the central window, ``|y - delta/2| <=
centre``, 2 d), the centre shear rate (least-squares slope of u there) and its ratio to the
mean rate ``(u(delta) - u(0))/delta``.  The bed criterion ``BED_RATE_FRACTION`` (centre rate
below 0.1 of the mean rate) is reported as ``bed_by_rate``, ``nu_c >= nu_bed`` as ``bed_by_nu``.

Uncertainty: production is split into ``groups`` (8) contiguous time groups of the profile
blocks; every number is computed on each group's profile and its standard error is the
spread of the group values over sqrt(groups).  The value reported is that of the whole
production's profile.  ``drift`` is the mean of the last half of the groups less that of the
first half, a check of steady state.

Modules: :mod:`.measure` (the definitions on one profile, slopes), :mod:`.run` (a run folder:
extraction over the measured window, time groups, the window's walls.dat and diag.dat),
:mod:`.theory` (the theory's bands); :func:`analyse` here joins them; the tables and figures
are :mod:`comparison.bb.bands.report`.
"""

from __future__ import annotations

import math

import numpy as np

from comparison.bb.bands.measure import (
    BED_RATE_FRACTION,
    BIN_WIDTH,
    CENTRE,
    DEFINITIONS,
    GROUPS,
    MIN_JUMP,
    RATE_FRACTION,
    SHEARED,
    SMOOTH,
    U_FRACTION,
    band_widths,
    slope,
    spread,
)
from comparison.bb.bands.run import in_regime, measure_run, series_se
from comparison.bb.bands.theory import bb_profile, composite_profile, theory_bands
from dem.runfolder import RunFolder
from theory.kit.errors import ParameterError
from theory.model import PAPER_BE_SLOPES

__all__ = ["analyse", "check_same_flow", "band_widths", "measure_run", "theory_bands", "composite_profile", "bb_profile", "slope",
           "spread", "series_se", "in_regime", "DEFINITIONS", "SHEARED", "BED_RATE_FRACTION", "BIN_WIDTH", "CENTRE",
           "GROUPS", "MIN_JUMP", "RATE_FRACTION", "SMOOTH", "U_FRACTION"]


def check_same_flow(folders) -> tuple:
    """(H, psi, e, epsilon, nu_s) that the run folders share (one theory curve per call), read
    from their scenes before any measurement; a ParameterError when they differ."""
    if not folders:
        raise ParameterError("RUN_DIR", None, "give at least one finished BB run folder")
    keys = {(rf.scene.H, rf.scene.psi, rf.scene.e, rf.scene.epsilon, rf.scene.nu_s) for rf in folders}
    if len(keys) > 1:
        raise ParameterError("RUN_DIR", ", ".join(rf.scene.name or rf.path.name for rf in folders),
                             "must share H, psi and the material (one theory curve per call)")
    return keys.pop()


def analyse(runs, *, groups=GROUPS, bin_width=BIN_WIDTH, start=0.0, rate_fraction=RATE_FRACTION, smooth=SMOOTH,
            centre=CENTRE, cache_dir=None) -> dict:
    """Measure every run, solve the theory at each (H, material) for the runs' U, fit slopes."""

    folders = [r if isinstance(r, RunFolder) else RunFolder.open(r) for r in runs]
    H, psi, e, eps, nus = check_same_flow(folders)
    meas = [measure_run(rf, groups=groups, bin_width=bin_width, start=start, rate_fraction=rate_fraction,
                        smooth=smooth, centre=centre, cache_dir=cache_dir) for rf in folders]
    meas.sort(key=lambda m: (m["H"], m["U"]))
    Us = [m["U"] for m in meas]
    grid = sorted(set(np.round(np.geomspace(max(0.2, min(Us) / 2), max(4.0, 1.5 * max(Us)), 16), 6)) | set(Us))
    th = theory_bands(H, grid, psi=psi, e=e, epsilon=eps, nu_s=nus, rate_fraction=rate_fraction, smooth=smooth,
                      centre=centre)
    at = {r["U"]: r for r in th["rows"]}
    for m in meas:
        m["theory"] = {k: v for k, v in at[m["U"]].items() if k != "profile"}
    slopes = {}
    for d in DEFINITIONS:
        slopes[d] = slope(Us, [m["whole"]["band"][d] for m in meas], [m["se"][f"band.{d}"] for m in meas])
    for k in SHEARED:
        slopes[f"half_{k}"] = slope(Us, [m["whole"]["sheared"][k] / 2 for m in meas],
                                    [m["se"][f"sheared.{k}"] / 2 for m in meas])
        slopes[f"theory_half_{k}"] = slope(Us, [at[u].get("definitions", {}).get(f"half_{k}", math.nan) for u in Us])
    slopes["theory_be"] = slope(Us, [at[u]["be_band"] for u in Us])
    for d in DEFINITIONS:
        slopes[f"theory_{d}"] = slope(Us, [at[u].get("definitions", {}).get(d, math.nan) for u in Us])
    return {"runs": meas, "theory": th, "slopes": slopes, "paper_be_slopes": PAPER_BE_SLOPES,
            "settings": {"groups": groups, "bin_width": bin_width, "start": start, "rate_fraction": rate_fraction,
                         "smooth": smooth, "centre": centre, "u_fraction": U_FRACTION}}
