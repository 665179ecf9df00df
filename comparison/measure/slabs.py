"""Exact geometry of spheres and branch vectors cut by a stack of parallel slabs.

Everything here is plain numpy on arrays of particles; the binning of
:mod:`comparison.measure.profiles` is built on two functions:

* :func:`sphere_slab_volumes` -- the exact volume of each sphere inside each slab (spherical caps),
  so volume fractions do not depend on where the centres fall;
* :func:`segment_slab_fractions` -- the fraction of each branch vector (centre to centre of a
  contact) inside each slab, which distributes a contact's ``f r`` over the slabs it crosses
  (the Irving-Kirkwood / method-of-planes contact stress).

Both return sparse triplets ``(row, bin, value)``; :func:`scatter` adds them into bins with
``numpy.bincount``.
"""

from __future__ import annotations

import math

import numpy as np

from theory.kit.errors import ParameterError


def make_edges(lo: float, hi: float, width: float, origin: float | None = None) -> np.ndarray:
    """Bin edges of width ``width`` that cover ``[lo, hi]``, one of them at ``origin`` (default lo)."""
    if not (math.isfinite(width) and width > 0):
        raise ParameterError("bin_width", width, "must be a finite number > 0")
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError("range", (lo, hi), "needs finite lo < hi")
    origin = lo if origin is None else float(origin)
    i0 = math.floor((lo - origin) / width + 1e-9)
    i1 = math.ceil((hi - origin) / width - 1e-9)
    return origin + width * np.arange(i0, i1 + 1, dtype=float)


def _cap_volume_below(t, yc, r):
    """Volume of the sphere (centre yc, radius r) below the plane y = t."""
    h = np.clip(t - (yc - r), 0.0, 2.0 * r)
    return math.pi * h * h * (3.0 * r - h) / 3.0


def _window(lo_pos, extent, edges):
    """The candidate bins of each item that starts at ``lo_pos`` and spans ``extent`` (uniform
    edges): ``(n, k)`` indices from the first bin it touches on, ``k`` enough for the longest."""
    w = edges[1] - edges[0]
    k = int(math.ceil(float(np.max(extent, initial=0.0)) / w)) + 2
    first = np.floor((lo_pos - edges[0]) / w).astype(np.int64)
    return first[:, None] + np.arange(k)[None, :]


def _triplets(bins, keep, values):
    """The sparse ``(rows, bins, values)`` of the ``(n, k)`` candidates where ``keep`` holds."""
    rows = np.broadcast_to(np.arange(bins.shape[0])[:, None], bins.shape)[keep]
    return rows, bins[keep], values[keep]


def sphere_slab_volumes(yc, r, edges):
    """Exact volume of each sphere inside each slab ``[edges[b], edges[b+1])``.

    Returns ``(rows, bins, volumes)``: sphere ``rows[j]`` has ``volumes[j]`` inside bin
    ``bins[j]``.  Volume outside the edges is returned separately as an array per sphere.
    Edges must be uniform.
    """
    yc = np.asarray(yc, dtype=float)
    r = np.broadcast_to(np.asarray(r, dtype=float), yc.shape)
    nb = len(edges) - 1
    w = edges[1] - edges[0]
    bins = _window(yc - r, 2.0 * r, edges)                 # (n, k)
    # the cap volume at the k + 1 edges of the window, differenced: one evaluation per edge
    planes = edges[0] + w * np.concatenate([bins, bins[:, -1:] + 1], axis=1)
    vol = np.diff(_cap_volume_below(planes, yc[:, None], r[:, None]), axis=1)
    inside = (bins >= 0) & (bins < nb)
    total = (4.0 / 3.0) * math.pi * r**3
    outside = total - np.where(inside, vol, 0.0).sum(axis=1)
    outside[np.abs(outside) < 1e-12 * total] = 0.0
    return (*_triplets(bins, inside & (vol > 0), vol), outside)


def segment_slab_fractions(y1, y2, edges):
    """Fraction of each segment ``[y2, y1]`` (along the binning axis) inside each slab.

    A segment parallel to the slabs (``y1 == y2``) lies wholly in the slab that holds it.
    Returns ``(rows, bins, fractions)``; fractions of a segment inside the edges add to 1, less
    the part outside.
    """
    y1 = np.asarray(y1, dtype=float)
    y2 = np.asarray(y2, dtype=float)
    nb = len(edges) - 1
    w = edges[1] - edges[0]
    a = np.minimum(y1, y2)
    b = np.maximum(y1, y2)
    length = b - a
    bins = _window(a, length, edges)
    lo = edges[0] + w * bins
    hi = lo + w
    overlap = np.clip(np.minimum(hi, b[:, None]) - np.maximum(lo, a[:, None]), 0.0, None)
    flat = length <= 1e-12 * w
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(flat[:, None], 0.0, overlap / np.where(flat, 1.0, length)[:, None])
    if flat.any():
        # a segment in one plane: the slab holding it (the upper slab when it sits on an edge)
        own = np.floor((a[flat] - edges[0]) / w).astype(np.int64)
        frac[flat] = (bins[flat] == own[:, None]).astype(float)
    return _triplets(bins, (bins >= 0) & (bins < nb) & (frac > 0), frac)


def scatter(bins, values, nb):
    """Sum ``values`` (1-d, or 2-d with one column per component) into ``nb`` bins."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return np.bincount(bins, weights=values, minlength=nb)[:nb]
    out = np.empty((nb,) + values.shape[1:])
    flat = values.reshape(values.shape[0], -1)
    out_flat = out.reshape(nb, -1)
    for j in range(flat.shape[1]):
        out_flat[:, j] = np.bincount(bins, weights=flat[:, j], minlength=nb)[:nb]
    return out
