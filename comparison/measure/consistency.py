"""Checks of extracted profiles against what they must equal, from outside the binning.

* volume: the spheres' volume in the bins, per frame, equals the number of spheres times
  their volume; the mean volume fraction over the box is that over the box volume;
* chunks: number density and mean flow velocity by centres equal LAMMPS's own ``fix
  ave/chunk`` output of the same run (exactly when it sampled at the dump steps); blocks
  missing from its series (a gap in its evenly spaced steps) are named;
* momentum: the stress is uniform across the gap and equals the wall tractions of the run
  (``sigma_yx = Fx_top/A = -Fx_bottom/A``, ``sigma_yy = Fy_top/A = -Fy_bottom/A``).

Each check returns a dict with the numbers and ``ok``.
"""

from __future__ import annotations

import math

import numpy as np

from dem.runfolder import read_chunks

#: A profile value agrees with its reference when within this many standard errors.
N_SIGMA = 3.0
#: Fewest blocks for a statistical check to give a verdict.
MIN_BLOCKS_CHECK = 8




def volume_check(prof, box_height: float | None = None, rtol: float = 1e-9) -> dict:
    """Slab volumes add up to the spheres' volume; the mean nu over the box is V_spheres/V_box."""
    got, ref = prof.particle_volume(), prof.sphere_volume()
    rel = abs(got - ref) / ref
    out = {"slab_volume_sum": got, "sphere_volume": ref, "rel_error": rel, "ok": bool(rel <= rtol)}
    if box_height is not None:
        out["mean_nu_box_expected"] = ref / (prof.area * box_height)
    return out


def chunks_check(prof, chunks: dict, step_range=None, rtol: float = 1e-9) -> dict:
    """Compare centre-binned density and velocity with fix ave/chunk rows in ``step_range``.

    Exact agreement (to ``rtol``) is expected when LAMMPS sampled the dump steps; otherwise
    (dem averages every few steps between dumps) agreement within the standard errors.  The
    blocks of chunks.dat come at evenly spaced steps; ``missing_steps`` lists those absent
    from the range (the comparison is then with the blocks there are, and ``note`` says so).
    """
    steps = chunks["steps"]
    lo, hi = step_range if step_range is not None else (steps.min(), steps.max())
    keep = (steps >= lo) & (steps <= hi)
    if not keep.any():
        return {"ok": None, "note": "no chunk rows in the profiles' step range"}
    missing = missing_steps(steps[keep])
    cp = prof.centre_profiles()
    coord = chunks["coord"]
    if len(coord) != len(cp["coord"]) or not np.allclose(cp["coord"], coord, atol=1e-9):
        return {"ok": None, "note": "chunk bins do not coincide with the profile's centre bins; extract the "
                                    "run folder (which bins centres on chunks.dat's edges) or use its bin width"}
    n_l = chunks["n"][keep].mean(axis=0)
    cnt = chunks["ncount"][keep]
    with np.errstate(invalid="ignore", divide="ignore"):
        v_l = (chunks["vx"][keep] * cnt).sum(axis=0) / cnt.sum(axis=0)
    n_m, v_m = cp["n"], cp["vx"]
    scale_n = max(float(np.max(np.abs(n_l))), 1e-300)
    dn = float(np.max(np.abs(n_m - n_l)))
    good = np.isfinite(v_l) & np.isfinite(v_m)
    dv = float(np.max(np.abs(v_m[good] - v_l[good]))) if good.any() else 0.0
    scale_v = max(float(np.max(np.abs(v_l[good]))) if good.any() else 1.0, 1e-300)
    exact = dn <= rtol * scale_n and dv <= rtol * scale_v
    se_n = cp["n_se"]
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.abs(n_m - n_l) / se_n
    z = z[np.isfinite(z) & (se_n > 0)]
    zmax = float(z.max()) if z.size else math.nan
    out = {"max_abs_n": dn, "max_rel_n": dn / scale_n, "max_abs_vx": dv, "max_rel_vx": dv / scale_v,
           "max_z_n": zmax, "exact": bool(exact), "bins": int(len(coord)), "rows": int(keep.sum()),
           "missing_steps": missing}
    notes = []
    if missing:
        shown = ", ".join(map(str, missing[:5])) + (", ..." if len(missing) > 5 else "")
        notes.append(f"chunks.dat lacks {len(missing)} of its blocks in the range (steps {shown}): compared with "
                     f"the {int(keep.sum())} it has")
    if exact:
        out["ok"] = True
    elif prof.n_blocks < MIN_BLOCKS_CHECK:
        out["ok"] = None
        notes.append(f"{prof.n_blocks} blocks: too few for a statistical verdict")
    else:
        # the largest of many z-scores: allow for the number of bins compared
        out["ok"] = bool(zmax <= N_SIGMA + 1)
    if notes:
        out["note"] = "; ".join(notes)
    return out


def missing_steps(steps) -> list[int]:
    """The steps absent from a series that comes every (smallest gap) steps, between its first
    and last."""
    s = np.unique(np.asarray(steps, dtype=np.int64))
    if len(s) < 3:
        return []
    every = int(np.diff(s).min())
    return sorted(set(range(int(s[0]), int(s[-1]) + 1, every)) - set(s.tolist()))


def core_mask(prof, y_bottom: float, y_top: float) -> np.ndarray:
    """Bins wholly between the two wall-sphere centre planes, one bin in from each."""
    e = prof.edges
    return (e[:-1] >= y_bottom + prof.bin_width) & (e[1:] <= y_top - prof.bin_width)


def momentum_check(prof, walls: dict, y_bottom: float, y_top: float) -> dict:
    """Uniformity of sigma_yx and sigma_yy across the core, and equality with the wall tractions."""
    prof.check_stress()
    area = walls.get("area") or prof.area
    m = core_mask(prof, y_bottom, y_top)
    out = {"bins": int(m.sum()), "blocks": prof.n_blocks}
    ok = True
    for name, top, bottom in (("sigma_xy", "fx_top", "fx_bottom"), ("sigma_yy", "fy_top", "fy_bottom")):
        v, se = getattr(prof, name)[m], prof.se(name)[m]
        w = 1.0 / np.where(se > 0, se, np.nan) ** 2
        mean = float(np.nansum(w * v) / np.nansum(w))
        spread = float(np.nanmax(np.abs(v - mean) / se)) if m.any() else math.nan
        t_top = float(np.mean(walls[top]) / area)
        t_bot = float(-np.mean(walls[bottom]) / area) if bottom in walls else math.nan
        se_mean = float(np.nanmean(se))            # bins are correlated: the mean's SE is no smaller
        rel = abs(mean - t_top) / abs(t_top)
        z = abs(mean - t_top) / se_mean if se_mean > 0 else math.inf
        out[name] = {"core_mean": mean, "top_traction": t_top, "bottom_traction": t_bot, "rel_diff": rel,
                     "z": z, "max_z_across_gap": spread}
        ok = ok and z <= N_SIGMA and spread <= N_SIGMA + 1
    out["ok"] = bool(ok) if prof.n_blocks >= MIN_BLOCKS_CHECK else None
    if out["ok"] is None:
        out["note"] = f"{prof.n_blocks} blocks: too few for a verdict (need {MIN_BLOCKS_CHECK})"
    return out


def run_checks(prof, rf) -> dict:
    """The checks of :mod:`comparison.measure.consistency` that a run folder's files allow."""

    out = {}
    out["volume"] = volume_check(prof)
    if rf.chunks is not None:
        lo, hi = int(prof.block_steps[0, 0]), int(prof.block_steps[-1, 1])
        out["chunks"] = chunks_check(prof, read_chunks(rf.chunks), (lo, hi))
    yb, yt = rf.y_walls
    if rf.walls is not None and prof.has_stress and yb is not None and yt is not None:
        dt = rf.dt
        t_min = prof.block_steps[0, 0] * dt if dt else None
        t_max = prof.block_steps[-1, 1] * dt if dt else None
        walls = rf.wall_tractions(t_min, t_max)
        if len(walls["fx_top"]) == 0:
            walls = rf.wall_tractions()
        out["momentum"] = momentum_check(prof, walls, yb, yt)
    return out
