"""The harness's own sums over the dumps of an SS run: stress, temperature, velocity profile, order.

Frames of ``production.dump`` (triclinic box, spheres) and ``contacts.dump`` (pairs: force on
id1 from id2 and the branch x(id1) - x(id2)) are read by :mod:`dem.dumps`.  Per frame, with V the box
volume and u_s = gamma_dot (y - ylo) e_x the streaming profile of fix deform,

    P_ab = [ sum_i m (v - u_s)_a (v - u_s)_b  +  sum_contacts b_a f_b ] / V,

LAMMPS's ``compute pressure`` with ``temp/deform`` (which also removes the box's slow dilation
in y from v_y, a correction of order (d ln L_y/dt L_y)^2 / T, below 10^-4 of P here; the sums
take it too when its rate is known).  The temperature is one third of the mean square of
v - u_s - <v - u_s>, about the local mean: the streaming profile plus the uniform drift that
Lees-Edwards crossings give the box (its x momentum random-walks; the kinetic P_xx of
compute pressure includes nu <v - u_s>_x^2, which the summary takes off).  The velocity profile is binned in y.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dem import contact, dumps, order

#: Bins of the velocity profile across the box height.
PROFILE_BINS = 8
#: Banding: in a block of frames, the binned u(y) departs from a straight line by more than
#: BAND_RESIDUAL gamma_dot L_y, or its slope from gamma_dot by more than BAND_SLOPE (relative).
BAND_RESIDUAL = 0.1
BAND_SLOPE = 0.2
#: Frames per block of the banding check: about BLOCK_STRAIN of shear.
BLOCK_STRAIN = 1.0


def iter_frames(path, kind: str = "atoms"):
    """Frames of a dump: dicts with step, box (:func:`dem.dumps.box`) and one array per column
    (``kind`` "atoms" for ``dump custom``, "local" for ``dump local``)."""
    for f in dumps.frames(path, kind):
        yield {"step": f.step, "box": dumps.box(f), **f.by_column()}


def peculiar(frame: dict, gamma_dot: float, ly_rate: float = 0.0) -> np.ndarray:
    """v - u_s of each sphere: the velocity less the streaming profile of fix deform,
    gamma_dot (y - ylo) e_x + ly_rate ((y - ylo)/L_y - 1/2) e_y (the second, the box's dilation,
    when its rate is known)."""
    v = np.column_stack([frame["vx"], frame["vy"], frame["vz"]])
    s = (frame["y"] - frame["box"]["ylo"]) / frame["box"]["ly"]
    v[:, 0] -= gamma_dot * frame["box"]["ly"] * s
    v[:, 1] -= ly_rate * (s - 0.5)
    return v


def kinetic_stress(frame: dict, gamma_dot: float, ly_rate: float = 0.0) -> np.ndarray:
    """sum m v' v' / V (3 x 3) about the streaming profile."""
    w = peculiar(frame, gamma_dot, ly_rate)
    m = frame.get("mass", np.full(len(w), contact.SPHERE_MASS))
    return (w * m[:, None]).T @ w / frame["box"]["volume"]


def contact_stress(cframe: dict, volume: float) -> np.ndarray:
    """sum b f / V (3 x 3) over the contacts of a ``contacts.dump`` frame."""
    f = np.column_stack([cframe["fn_x"] + cframe["ft_x"], cframe["fn_y"] + cframe["ft_y"],
                         cframe["fn_z"] + cframe["ft_z"]])
    b = np.column_stack([cframe["bx"], cframe["by"], cframe["bz"]])
    return b.T @ f / volume


def temperature(frame: dict, gamma_dot: float) -> float:
    """One third of the mean square velocity about the local mean (streaming profile + drift)."""
    w = peculiar(frame, gamma_dot)
    w -= w.mean(axis=0)
    return float(np.mean(np.sum(w * w, axis=1)) / 3.0)


def profile(frame: dict, bins: int = PROFILE_BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bin centres y - ylo, sum of v_x, counts) of one frame in `bins` slabs across the height."""
    box = frame["box"]
    s = np.clip((frame["y"] - box["ylo"]) / box["ly"], 0.0, 1.0 - 1e-12)
    k = (s * bins).astype(int)
    sums = np.bincount(k, weights=frame["vx"], minlength=bins)
    counts = np.bincount(k, minlength=bins).astype(float)
    return (np.arange(bins) + 0.5) / bins * box["ly"], sums, counts


def banding(frames: list[dict], gamma_dot: float, frames_per_block: int) -> dict:
    """The velocity profile of each block of frames against gamma_dot (y - ylo) + c.

    For each block the binned mean u(y) is fitted by a straight line; the block is banded when
    the largest residual exceeds BAND_RESIDUAL gamma_dot L_y or the slope departs from gamma_dot
    by more than BAND_SLOPE.  Returns the worst block, the mean profile and the verdict."""
    blocks = []
    all_sums = all_counts = None
    y_all = []
    for start in range(0, len(frames), max(1, frames_per_block)):
        block = frames[start:start + frames_per_block]
        sums = counts = 0.0
        ly = []
        for f in block:
            y, s, c = profile(f)
            sums, counts = sums + s, counts + c
            ly.append(f["box"]["ly"])
            y_all.append(y)
        all_sums = sums if all_sums is None else all_sums + sums
        all_counts = counts if all_counts is None else all_counts + counts
        u = sums / np.maximum(counts, 1)
        yc = (np.arange(PROFILE_BINS) + 0.5) / PROFILE_BINS * np.mean(ly)
        slope, icpt = np.polyfit(yc, u, 1)
        resid = float(np.max(np.abs(u - (slope * yc + icpt))) / (gamma_dot * np.mean(ly)))
        blocks.append({"slope_over_gamma_dot": float(slope / gamma_dot), "max_residual": resid,
                       "banded": bool(resid > BAND_RESIDUAL or abs(slope / gamma_dot - 1) > BAND_SLOPE)})
    if not blocks:
        return {"banded": False, "blocks": 0, "why": "no frames"}
    worst = max(blocks, key=lambda b: b["max_residual"])
    y = np.mean(y_all, axis=0)
    u = all_sums / np.maximum(all_counts, 1)
    return {"banded": any(b["banded"] for b in blocks), "blocks": len(blocks),
            "banded_blocks": int(sum(b["banded"] for b in blocks)),
            "worst_max_residual": worst["max_residual"],
            "slope_over_gamma_dot": [b["slope_over_gamma_dot"] for b in blocks],
            "residual_limit": BAND_RESIDUAL, "slope_limit": BAND_SLOPE,
            "profile": {"y_minus_ylo": y.tolist(), "u_x": u.tolist(), "u_linear": (gamma_dot * y).tolist()}}


def analyse(folder, gamma_dot: float, frames_per_block: int, order_frames: int = 5) -> dict:
    """Everything the summary takes from the dumps of a run folder."""
    folder = Path(folder)
    frames = list(iter_frames(folder / "production.dump"))
    if not frames:
        raise ValueError("production.dump holds no frame")
    temps = [temperature(f, gamma_dot) for f in frames]
    slopes = []
    for f in frames:
        y, s, c = profile(f)
        slopes.append(np.polyfit(y, s / np.maximum(c, 1), 1)[0])
    q6s, solids = [], []
    for f in frames[-order_frames:]:
        pos = np.column_stack([f["x"], f["y"], f["z"]]) - np.array([f["box"]["xlo"], f["box"]["ylo"], f["box"]["zlo"]])
        q, sf = order.solid_fraction_triclinic(pos, f["box"])
        q6s.append(q)
        solids.append(sf)
    return {"frames": frames, "n_frames": len(frames), "n_spheres": len(frames[-1]["x"]),
            "temperature_frames": np.array(temps), "profile_slopes": np.array(slopes),
            "banding": banding(frames, gamma_dot, frames_per_block),
            "q6_mean": float(np.mean(q6s)), "solid_fraction": float(np.mean(solids))}


def stress_frames(folder, gamma_dot: float, ly_rates: dict | None = None) -> list[dict]:
    """Per contact-dump frame: the step and the harness's kinetic, contact and total stress
    (``ly_rates``: the box's dilation rate by step, as press.dat records it)."""
    folder = Path(folder)
    atoms = {f["step"]: f for f in iter_frames(folder / "production.dump")}
    out = []
    for c in iter_frames(folder / "contacts.dump", kind="local"):
        f = atoms.get(c["step"])
        if f is None:
            continue
        rate = (ly_rates or {}).get(c["step"], 0.0)
        kin = kinetic_stress(f, gamma_dot, rate)
        con = contact_stress(c, f["box"]["volume"])
        w = peculiar(f, gamma_dot, rate)
        w -= w.mean(axis=0)
        out.append({"step": c["step"], "kinetic": kin, "contact": con, "total": kin + con,
                    "temperature": float(np.mean(np.sum(w * w, axis=1)) / 3.0)})
    return out


def frames_per_block(n_dump_steps: int, dt: float, gamma_dot: float) -> int:
    """Frames in BLOCK_STRAIN of shear."""
    return max(1, int(round(BLOCK_STRAIN / (gamma_dot * n_dump_steps * dt)))) if math.isfinite(gamma_dot) else 1
