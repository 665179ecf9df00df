"""Crystallisation check: bond-orientational order of the flowing spheres.

Per sphere, q6m is the mean of Y6m over the bonds to the neighbours within ``CUTOFF`` and
Q6 = sqrt(4 pi/13 sum_m |q6m|^2) (Steinhardt, Nelson & Ronchetti 1983; fcc gives 0.575).
With few neighbours Q6 is high even without order, so the verdict uses the solid-like
fraction of ten Wolde, Ruiz-Montero & Frenkel (1996): a bond is "connected" when the normalised
q6 vectors of its two ends have a scalar product above ``BOND_D6``; a sphere is solid-like
with at least ``MIN_CONNECTED`` connected bonds; a layer whose solid-like fraction exceeds
``CRYSTAL_FRACTION`` is reported as crystallised.
"""

from __future__ import annotations

import io

import numpy as np

from . import dumps

CUTOFF = 1.2
BOND_D6 = 0.7
MIN_CONNECTED = 7
CRYSTAL_FRACTION = 0.5


def _qlm(positions, Lx, Lz, cutoff):
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, float)
    y = pos[:, 1]
    shift = y.min() - 1.0
    height = y.max() - shift + 2 * cutoff + 1.0
    wrapped = np.column_stack([np.mod(pos[:, 0], Lx), y - shift, np.mod(pos[:, 2], Lz)])
    tree = cKDTree(wrapped, boxsize=[Lx, height * 4, Lz])
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((len(pos), 13), complex), np.zeros(len(pos)), pairs
    dv = wrapped[pairs[:, 1]] - wrapped[pairs[:, 0]]
    dv[:, 0] -= np.round(dv[:, 0] / Lx) * Lx
    dv[:, 2] -= np.round(dv[:, 2] / Lz) * Lz
    return _qlm_from_pairs(len(pos), pairs, dv)


def _qlm_from_pairs(n: int, pairs: np.ndarray, dv: np.ndarray):
    """q6m of each of n spheres from its bonds: index pairs (i, j) and bond vectors x_j - x_i."""
    from scipy.special import sph_harm_y

    qlm = np.zeros((n, 13), complex)
    count = np.zeros(n)
    if len(pairs) == 0:
        return qlm, count, pairs
    r = np.linalg.norm(dv, axis=1)
    theta = np.arccos(np.clip(dv[:, 1] / r, -1, 1))  # polar angle about y (any axis will do)
    phi = np.arctan2(dv[:, 2], dv[:, 0])
    for k, m in enumerate(range(-6, 7)):
        ylm = sph_harm_y(6, m, theta, phi)  # Y6m(-r) = Y6m(r): the same from both ends
        np.add.at(qlm[:, k], pairs[:, 0], ylm)
        np.add.at(qlm[:, k], pairs[:, 1], ylm)
    np.add.at(count, pairs[:, 0], 1)
    np.add.at(count, pairs[:, 1], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        qlm /= np.maximum(count, 1)[:, None]
    return qlm, count, pairs


def q6(positions: np.ndarray, Lx: float, Lz: float, cutoff: float = CUTOFF) -> np.ndarray:
    """Q6 of each sphere (periodic in x and z, not in y); NaN for a sphere without neighbours."""
    qlm, count, _ = _qlm(positions, Lx, Lz, cutoff)
    out = np.sqrt(4 * np.pi / 13 * np.sum(np.abs(qlm) ** 2, axis=1))
    out[count == 0] = np.nan
    return out


def solid_fraction(positions: np.ndarray, Lx: float, Lz: float, cutoff: float = CUTOFF) -> float:
    """Fraction of solid-like spheres (ten Wolde et al. 1996; see the module docstring)."""
    return _solid_fraction(*_qlm(positions, Lx, Lz, cutoff))


def triclinic_bonds(positions: np.ndarray, box: dict, cutoff: float = CUTOFF):
    """Bonds shorter than cutoff in a fully periodic triclinic box (edges a = (lx, 0, 0),
    b = (xy, ly, 0), c = (0, 0, lz)): index pairs (i, j), i < j, and vectors x_j - x_i (nearest
    image, found among the 27 neighbouring cells; the box sides must exceed 2 cutoff)."""
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, float)
    a = np.array([box["lx"], 0.0, 0.0])
    b = np.array([box["xy"], box["ly"], 0.0])
    c = np.array([0.0, 0.0, box["lz"]])
    shifts = np.array([i * a + j * b + k * c for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
    images = (pos[None, :, :] + shifts[:, None, :]).reshape(-1, 3)
    owner = np.tile(np.arange(len(pos)), len(shifts))
    found = cKDTree(images).query_ball_point(pos, cutoff)
    ii = np.repeat(np.arange(len(pos)), [len(f) for f in found])
    jj_img = np.concatenate([np.asarray(f, int) for f in found]) if len(ii) else np.zeros(0, int)
    jj = owner[jj_img]
    keep = ii < jj
    pairs = np.column_stack([ii[keep], jj[keep]])
    dv = images[jj_img[keep]] - pos[ii[keep]]
    return pairs, dv


def solid_fraction_triclinic(positions: np.ndarray, box: dict, cutoff: float = CUTOFF) -> tuple[float, float]:
    """(mean Q6, solid-like fraction) of spheres in a periodic triclinic box (see triclinic_bonds)."""
    pairs, dv = triclinic_bonds(positions, box, cutoff)
    qlm, count, pairs = _qlm_from_pairs(len(positions), pairs, dv)
    q = np.sqrt(4 * np.pi / 13 * np.sum(np.abs(qlm) ** 2, axis=1))
    q[count == 0] = np.nan
    return float(np.nanmean(q)) if np.any(count > 0) else float("nan"), _solid_fraction(qlm, count, pairs)


def _solid_fraction(qlm, count, pairs) -> float:
    if len(pairs) == 0:
        return 0.0
    norm = np.linalg.norm(qlm, axis=1)
    unit = qlm / np.where(norm > 0, norm, 1)[:, None]
    d6 = np.real(np.sum(unit[pairs[:, 0]] * np.conj(unit[pairs[:, 1]]), axis=1))
    conn = np.zeros(len(qlm))
    good = d6 > BOND_D6
    np.add.at(conn, pairs[good, 0], 1)
    np.add.at(conn, pairs[good, 1], 1)
    return float(np.mean(conn >= MIN_CONNECTED))


def last_frames(path, n_frames: int = 5):
    """(type, x, y, z) arrays of the last n_frames frames of a production.dump."""
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(0)
        head = fh.read(65536).decode(errors="replace").splitlines()
        # frames have a fixed atom count: read only the tail that holds the last n_frames
        n_atoms = int(head[3])
        frame_bytes = 600 + n_atoms * 10 * 21
        start = max(0, size - (n_frames + 1) * frame_bytes)
        fh.seek(start)
        text = fh.read().decode(errors="replace")
    tail = io.StringIO(text[text.index("ITEM: TIMESTEP"):])
    frames = [f.by_column() for f in dumps.read_frames(tail, path, first_index=None)]
    return frames[-n_frames:]


def layer_order(dump_path, Lx: float, Lz: float, n_frames: int = 5) -> dict:
    """Mean Q6 and solid-like fraction of the flowing spheres over the last frames."""
    q, s = [], []
    for f in last_frames(dump_path, n_frames):
        flow = f["type"] == 1
        pos = np.column_stack([f["x"][flow], f["y"][flow], f["z"][flow]])
        q.append(np.nanmean(q6(pos, Lx, Lz)))
        s.append(solid_fraction(pos, Lx, Lz))
    if not q:
        return {"q6_mean": float("nan"), "solid_fraction": float("nan")}
    return {"q6_mean": float(np.mean(q)), "solid_fraction": float(np.mean(s))}
