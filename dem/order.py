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
import math

import numpy as np

from dem import dumps

CUTOFF = 1.2
BOND_D6 = 0.7
MIN_CONNECTED = 7
CRYSTAL_FRACTION = 0.5


def y6m(theta, phi) -> np.ndarray:
    """Y6m(theta, phi) for m = -6 .. 6 (the columns): orthonormal, with the Condon-Shortley phase
    (the convention of scipy.special.sph_harm_y, which a test checks it against), from the
    associated Legendre functions by their standard recurrences.  numpy only, so that the summary
    of a run between walls does not import scipy (whose import costs a third of the harness's
    whole share of a small run)."""
    x, s = np.cos(theta), np.sin(theta)
    out = np.empty((len(x), 13), complex)
    pmm = np.ones(len(x))
    for m in range(7):
        if m:
            pmm = -(2 * m - 1) * s * pmm  # P_m^m
        p0, p1 = pmm, x * (2 * m + 1) * pmm  # P_m^m, P_{m+1}^m
        for l in range(m + 2, 7):
            p0, p1 = p1, ((2 * l - 1) * x * p1 - (l + m - 1) * p0) / (l - m)
        plm = pmm if m == 6 else p1
        y = math.sqrt(13 / (4 * math.pi) * math.factorial(6 - m) / math.factorial(6 + m)) * plm * np.exp(1j * m * phi)
        out[:, 6 + m] = y
        out[:, 6 - m] = (-1) ** m * np.conj(y)
    return out


def layer_bonds(positions, Lx: float, Lz: float, cutoff: float = CUTOFF):
    """Bonds shorter than cutoff among spheres periodic in x (Lx) and z (Lz), not in y: index
    pairs (i, j), i < j, and vectors x_j - x_i (nearest image).  Sorted in y, each sphere is
    paired with those above it within cutoff in y, then kept by its nearest-image distance."""
    pos = np.asarray(positions, float)
    order = np.argsort(pos[:, 1], kind="stable")
    p = pos[order]
    count = np.searchsorted(p[:, 1], p[:, 1] + cutoff, side="right") - np.arange(len(p)) - 1
    a = np.repeat(np.arange(len(p)), count)
    b = np.arange(len(a)) - np.repeat(np.cumsum(count) - count, count) + a + 1
    dv = p[b] - p[a]
    dv[:, 0] -= np.round(dv[:, 0] / Lx) * Lx
    dv[:, 2] -= np.round(dv[:, 2] / Lz) * Lz
    keep = np.einsum("ij,ij->i", dv, dv) < cutoff * cutoff
    i, j, dv = order[a[keep]], order[b[keep]], dv[keep]
    swap = i > j
    i[swap], j[swap] = j[swap], i[swap]
    dv[swap] *= -1.0
    return np.column_stack([i, j]), dv


def _qlm(positions, Lx, Lz, cutoff):
    pairs, dv = layer_bonds(positions, Lx, Lz, cutoff)
    return _qlm_from_pairs(len(positions), pairs, dv)


def _qlm_from_pairs(n: int, pairs: np.ndarray, dv: np.ndarray):
    """q6m of each of n spheres from its bonds: index pairs (i, j) and bond vectors x_j - x_i."""
    qlm = np.zeros((n, 13), complex)
    count = np.zeros(n)
    if len(pairs) == 0:
        return qlm, count, pairs
    r = np.linalg.norm(dv, axis=1)
    theta = np.arccos(np.clip(dv[:, 1] / r, -1, 1))  # polar angle about y (any axis will do)
    phi = np.arctan2(dv[:, 2], dv[:, 0])
    ylm = y6m(theta, phi)  # Y6m(-r) = Y6m(r): the same from both ends
    for k in range(13):
        np.add.at(qlm[:, k], pairs[:, 0], ylm[:, k])
        np.add.at(qlm[:, k], pairs[:, 1], ylm[:, k])
    np.add.at(count, pairs[:, 0], 1)
    np.add.at(count, pairs[:, 1], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        qlm /= np.maximum(count, 1)[:, None]
    return qlm, count, pairs


def q6(positions: np.ndarray, Lx: float, Lz: float, cutoff: float = CUTOFF) -> np.ndarray:
    """Q6 of each sphere (periodic in x and z, not in y); NaN for a sphere without neighbours."""
    qlm, count, _ = _qlm(positions, Lx, Lz, cutoff)
    return _q6(qlm, count)


def _q6(qlm, count) -> np.ndarray:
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
    q = _q6(qlm, count)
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


def layer_order(frames, Lx: float, Lz: float) -> dict:
    """Mean Q6 and solid-like fraction of the flowing spheres (type 1) over dump frames (those of
    :func:`last_frames`)."""
    q, s = [], []
    for f in frames:
        flow = f["type"] == 1
        pos = np.column_stack([f["x"][flow], f["y"][flow], f["z"][flow]])
        qlm, count, pairs = _qlm(pos, Lx, Lz, CUTOFF)
        q.append(np.nanmean(_q6(qlm, count)))
        s.append(_solid_fraction(qlm, count, pairs))
    if not q:
        return {"q6_mean": float("nan"), "solid_fraction": float("nan")}
    return {"q6_mean": float(np.mean(q)), "solid_fraction": float(np.mean(s))}
