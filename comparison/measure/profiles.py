"""Profiles across the gap: sums per block, divided once.

:class:`ProfileAccumulator` turns frames into *sums per block* (the habit of MDAnalysis's
``AnalysisBase``: validate in ``__init__``, work per frame, divide at the end).  A block is a
run of consecutive frames; for each bin of the stack of slabs it holds

==============  =====================================================================
``n_frames``    frames in the block (and ``n_contact_frames``: frames with contacts)
``vol_flow``    sum over frames of the exact volume of flowing spheres in the slab
``vol_all``     the same for all spheres (wall spheres too)
``count``       number of flowing-sphere *centres* in the slab (what ``fix ave/chunk`` counts)
``vx_count``    sum of their flow velocities (ditto)
``mass``        sum of ``w m``, ``w`` the fraction of a sphere's volume in the slab
``mom``         sum of ``w m v`` (3)
``cmass``,      sums of ``m``, ``m v`` (3) and ``m y`` over the flowing-sphere centres in the
``cmom``,       slab: the block's local mean velocity ``cmom/cmass`` at the height
``cmy``         ``cmy/cmass`` (which lies inside the slab, so the heights increase)
``kin``         sum of ``w m c c`` (3x3), ``c = v - u(y_i)`` the fluctuation about the mean
                velocity profile of the block's *window* (``mean_window`` frames, default
                100, a whole number of blocks) at the particle's own height: the points
                ``(cmy/cmass, cmom/cmass)`` joined linearly (extrapolated at the ends), so a
                linear velocity profile is subtracted exactly
``contact``     sum over contacts of ``r f`` times the fraction of the branch vector ``r``
                (first centre minus second) inside the slab (3x3; ``f`` on the first from
                the second)
==============  =====================================================================

so blocks, halves of a run and replicas merge by adding (:meth:`Profiles.merge`; exactly so
when the pieces split at a window boundary).  The temperature is ``T = tr(kin) / (3 mass)``:
one third of the mean square fluctuation about the *local* mean velocity, never
``<v^2> - <v>^2``.  The mean profile is pooled over a window of frames, so blocks can be short
(fine blocking for the uncertainties) while the reference profile has many samples per bin (a
mean estimated from n samples lowers T by about 1/n).  ``chunk_count``/``chunk_vx`` are the
centre counts and velocities on optional separate edges (those of a run's chunks.dat).

Stresses use LAMMPS's sign (``compute pressure``): compressive positive,
``sigma_ab = [sum m c_a c_b + sum r_a f_b] / V``.  ``sigma[y, x]`` is the x-traction on planes of
constant y, which the momentum balance makes uniform: it equals the force of the flow on the
top wall per unit area, ``Fx_top / A`` (negative when the top wall moves at +U), and
``sigma_yy = Fy_top / A = p``.  The theory's shear stress is ``s = -sigma_yx``.

The contact part is distributed along each branch vector over the slabs it crosses (the
Irving-Kirkwood form with a line kernel), from the pair-by-pair contact dump.  Per-atom stress
(``compute stress/atom``) was not used: it puts each contact's virial at the two centres, half
each, which smears a slab's stress over +-d/2 and breaks the exact balance with the wall
tractions at bin widths below a diameter; and it cannot separate the part carried across a
given plane.
"""

from __future__ import annotations

import math

import numpy as np

from comparison.measure import blocking
from comparison.measure.slabs import scatter, segment_slab_fractions, sphere_slab_volumes
from comparison.measure.store import read_profiles, write_profiles
from theory.kit.errors import NotComputedError, ParameterError
from theory.kit.numfmt import finite

AXES = {"x": 0, "y": 1, "z": 2}

#: Names of the per-block sums and their per-bin shape.
SUM_SHAPES = {
    "n_frames": (),
    "n_contact_frames": (),
    "vol_flow": (None,),
    "vol_all": (None,),
    "count": (None,),
    "vx_count": (None,),
    "mass": (None,),
    "mom": (None, 3),
    "cmass": (None,),
    "cmom": (None, 3),
    "cmy": (None,),
    "kin": (None, 3, 3),
    "contact": (None, 3, 3),
    "outside": (),
    "sphere_volume": (),
    "chunk_count": ("c",),
    "chunk_vx": ("c",),
}

#: Frames pooled for the local mean velocity profile (the temperature's reference).
DEFAULT_MEAN_WINDOW = 100


def check_axes(axis, flow) -> None:
    """The binning direction and the flow direction: two different ones of x, y, z."""
    if axis not in AXES:
        raise ParameterError("axis", axis, "must be one of x, y, z")
    if flow not in AXES or flow == axis:
        raise ParameterError("flow", flow, f"must be one of x, y, z other than the axis {axis}")


def _empty_sums(nb, nc=0):
    size = {None: nb, "c": nc}
    return {k: np.zeros(tuple(size.get(s, s) if not isinstance(s, int) else s for s in shape))
            for k, shape in SUM_SHAPES.items()}


class ProfileAccumulator:
    """Bins frames into block sums.  Parameters are validated here, before any frame.

    edges:       uniform bin edges along ``axis`` (see :func:`comparison.measure.slabs.make_edges`)
    area:        cross-section of the box normal to ``axis`` (each frame must have it)
    axis, flow:  binning and flow directions, 'x', 'y' or 'z' (default y and x)
    flow_types:  atom types of the flowing spheres (the rest are wall spheres)
    block_frames: frames per block (the unit of the uncertainty estimate and of merging)
    """

    def __init__(self, edges, area, *, axis="y", flow="x", flow_types=(1,), block_frames=10, mean_window=None,
                 chunk_edges=None):
        edges = np.asarray(edges, dtype=float)
        if edges.ndim != 1 or len(edges) < 2 or not np.all(np.isfinite(edges)):
            raise ParameterError("edges", None, "need at least two finite bin edges")
        w = np.diff(edges)
        if not np.all(w > 0) or not np.allclose(w, w[0], rtol=1e-9, atol=0):
            raise ParameterError("edges", None, "must be increasing and uniformly spaced")
        check_axes(axis, flow)
        if not (isinstance(block_frames, int) and block_frames >= 1):
            raise ParameterError("block_frames", block_frames, "must be an integer >= 1")
        if mean_window is None:
            mean_window = max(block_frames, DEFAULT_MEAN_WINDOW)
        if not (isinstance(mean_window, int) and mean_window >= 1):
            raise ParameterError("mean_window", mean_window, "must be an integer >= 1")
        if not (math.isfinite(area) and area > 0):
            raise ParameterError("area", area, "must be a finite number > 0")
        if chunk_edges is not None:
            chunk_edges = np.asarray(chunk_edges, dtype=float)
            cw = np.diff(chunk_edges)
            if chunk_edges.ndim != 1 or len(chunk_edges) < 2 or not np.all(cw > 0) or \
                    not np.allclose(cw, cw[0], rtol=1e-9, atol=0):
                raise ParameterError("chunk_edges", None, "must be increasing and uniformly spaced")
        self.chunk_edges = chunk_edges
        self.nc = 0 if chunk_edges is None else len(chunk_edges) - 1
        # whole sum-blocks per mean window
        self.window_blocks = max(1, -(-mean_window // block_frames))
        self.edges = edges
        self.width = float(w[0])
        self.area = float(area)
        self.axis, self.flow = axis, flow
        self.a, self.f = AXES[axis], AXES[flow]
        self.flow_types = tuple(int(t) for t in flow_types)
        self.block_frames = block_frames
        self.nb = len(edges) - 1
        self.centres = 0.5 * (edges[1:] + edges[:-1])
        self.blocks: list[dict] = []
        self.block_steps: list[tuple[int, int]] = []
        self._window: list[dict] = []        # closed sum-blocks waiting for the window's mean profile
        self._window_steps: list[tuple[int, int]] = []
        self._pending: list = []             # per frame: (block in window, y, radius, mass, v) of the flow
        self._cur = None

    # ------------------------------------------------------------------ per frame
    def add_frame(self, frame, contacts=None):
        """Add one :class:`~comparison.measure.reader.Frame` (and its contacts, or None)."""
        L = frame.length
        area = float(np.prod(np.delete(L, self.a)))
        if abs(area - self.area) > 1e-9 * self.area:
            raise ParameterError("area", area, f"the box cross-section changed (expected {self.area:.12g}); "
                                 "profiles need a fixed area normal to the axis")
        if self._cur is None:
            self._cur = _empty_sums(self.nb, self.nc)
            self._first_step = frame.step
        s, nb, a = self._cur, self.nb, self.a
        y = frame.pos[:, a]
        rows, bins, vol, outside = sphere_slab_volumes(y, frame.radius, self.edges)
        flow = np.isin(frame.types, self.flow_types)
        sv = (4.0 / 3.0) * math.pi * frame.radius**3
        s["vol_all"] += scatter(bins, vol, nb)
        s["sphere_volume"] += float(sv.sum())
        s["outside"] += float(outside[flow].sum())
        fr = flow[rows]
        rows_f, bins_f, vol_f = rows[fr], bins[fr], vol[fr]
        s["vol_flow"] += scatter(bins_f, vol_f, nb)
        wm = vol_f / sv[rows_f] * frame.mass[rows_f]
        s["mass"] += scatter(bins_f, wm, nb)
        s["mom"] += scatter(bins_f, wm[:, None] * frame.vel[rows_f], nb)
        # centres, as fix ave/chunk bins them
        yi = y[flow]
        cb = np.floor((yi - self.edges[0]) / self.width).astype(np.int64)
        ok = (cb >= 0) & (cb < nb)
        s["count"] += np.bincount(cb[ok], minlength=nb)[:nb]
        s["vx_count"] += np.bincount(cb[ok], weights=frame.vel[flow][ok, self.f], minlength=nb)[:nb]
        mc = frame.mass[flow][ok]
        s["cmass"] += scatter(cb[ok], mc, nb)
        s["cmom"] += scatter(cb[ok], mc[:, None] * frame.vel[flow][ok], nb)
        s["cmy"] += scatter(cb[ok], mc * yi[ok], nb)
        if self.nc:
            ce = self.chunk_edges
            kb = np.floor((yi - ce[0]) / (ce[1] - ce[0])).astype(np.int64)
            okc = (kb >= 0) & (kb < self.nc)
            s["chunk_count"] += np.bincount(kb[okc], minlength=self.nc)[: self.nc]
            s["chunk_vx"] += np.bincount(kb[okc], weights=frame.vel[flow][okc, self.f], minlength=self.nc)[: self.nc]
        # kept for the second pass (fluctuations about the window's mean profile): per flowing
        # sphere only (48 bytes), the slab overlaps are recomputed then
        self._pending.append((len(self._window), y[flow].copy(), frame.radius[flow].copy(),
                              frame.mass[flow].copy(), frame.vel[flow].copy()))
        s["n_frames"] += 1
        if contacts is not None:
            self._add_contacts(frame, contacts, s)
            s["n_contact_frames"] += 1
        if s["n_frames"] >= self.block_frames:
            self._close_block(frame.step)

    def _add_contacts(self, frame, c, s):
        if c.step != frame.step:
            raise ParameterError("contacts", c.step, f"contact frame step differs from the dump's step {frame.step}")
        n = len(c.id1)
        if n == 0:
            return
        ids = frame.ids
        i1 = np.searchsorted(ids, c.id1)
        i2 = np.searchsorted(ids, c.id2)
        bad = (i1 >= len(ids)) | (i2 >= len(ids))
        i1c, i2c = np.minimum(i1, len(ids) - 1), np.minimum(i2, len(ids) - 1)
        if bad.any() or np.any(ids[i1c] != c.id1) or np.any(ids[i2c] != c.id2):
            raise ParameterError("contacts", int(c.step), "names atom ids that are not in the dump frame")
        p1 = frame.pos[i1c]
        if c.branch is not None:
            r = c.branch
        else:
            r = p1 - frame.pos[i2c]
            L = frame.length
            for k in range(3):
                if frame.periodic[k]:
                    r[:, k] -= L[k] * np.round(r[:, k] / L[k])
        y1 = p1[:, self.a]
        y2 = y1 - r[:, self.a]
        rows, bins, frac = segment_slab_fractions(y1, y2, self.edges)
        rf = r[:, :, None] * c.force[:, None, :]            # r_a f_b
        s["contact"] += scatter(bins, frac[:, None, None] * rf[rows], self.nb)

    def _close_block(self, last_step):
        if self._cur is None:
            return
        self._window.append(self._cur)
        self._window_steps.append((self._first_step, last_step))
        self._cur = None
        if len(self._window) >= self.window_blocks:
            self._close_window()

    def _close_window(self):
        """Second pass: the window's mean velocity profile at each particle's own height."""
        if not self._window:
            return
        cmass = sum(b["cmass"] for b in self._window)
        cmom = sum(b["cmom"] for b in self._window)
        cmy = sum(b["cmy"] for b in self._window)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = cmom / cmass[:, None]
            ybar = cmy / cmass
        good = cmass > 0
        if good.any():
            xc, uc = ybar[good], u[good]
            for k, yf, rf, mf, vf in self._pending:
                rows, bins, vol, _ = sphere_slab_volumes(yf, rf, self.edges)
                wm = vol / ((4.0 / 3.0) * math.pi * rf[rows] ** 3) * mf[rows]
                c = (vf - interp_linear(yf, xc, uc))[rows]
                self._window[k]["kin"] += scatter(bins, wm[:, None, None] * c[:, :, None] * c[:, None, :], self.nb)
        self.blocks.extend(self._window)
        self.block_steps.extend(self._window_steps)
        self._window, self._window_steps, self._pending = [], [], []

    def finish(self, last_step=None):
        """Close the last (partial) block and window; returns the number of blocks."""
        if self._cur is not None:
            self._close_block(last_step if last_step is not None else self._first_step)
        self._close_window()
        return len(self.blocks)

    def result(self, **meta) -> "Profiles":
        self.finish()
        if not self.blocks:
            raise ParameterError("frames", 0, "no frames were read: nothing to average")
        sums = {k: np.stack([b[k] for b in self.blocks]) for k in SUM_SHAPES}
        settings = {"axis": self.axis, "flow": self.flow, "flow_types": list(self.flow_types),
                    "block_frames": self.block_frames, "mean_window_blocks": self.window_blocks}
        if self.nc:
            meta = {**meta, "chunk_edges": self.chunk_edges.tolist()}
        return Profiles(self.edges, self.area, sums, np.array(self.block_steps, dtype=np.int64), settings, meta)


def interp_linear(x, xp, fp):
    """Piecewise-linear interpolation of the columns of ``fp`` at ``x``, extrapolated linearly
    beyond the ends (so a linear profile is reproduced exactly everywhere)."""
    if len(xp) == 1:
        return np.broadcast_to(fp[0], (len(x), fp.shape[1])).copy()
    j = np.clip(np.searchsorted(xp, x) - 1, 0, len(xp) - 2)
    t = (x - xp[j]) / (xp[j + 1] - xp[j])
    return fp[j] + t[:, None] * (fp[j + 1] - fp[j])


# ---------------------------------------------------------------------- derived quantities
def quantities(s: dict, edges, area, axis="y", flow="x") -> dict:
    """Profiles from (summed) arrays; works with or without a leading block axis."""
    a, f = AXES[axis], AXES[flow]
    vslab = area * (edges[1] - edges[0])
    nf = np.asarray(s["n_frames"], dtype=float)[..., None]
    nc = np.asarray(s["n_contact_frames"], dtype=float)[..., None, None, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = s["mom"] / s["mass"][..., None]
        T = np.trace(s["kin"], axis1=-2, axis2=-1) / (3.0 * s["mass"])
        sig_k = s["kin"] / (nf[..., None, None] * vslab)
        sig_c = np.where(nc > 0, s["contact"] / (np.where(nc > 0, nc, 1.0) * vslab), np.nan)
        sig = sig_k + sig_c
        out = {
            "nu": s["vol_flow"] / (nf * vslab),
            "nu_all": s["vol_all"] / (nf * vslab),
            "n": s["count"] / (nf * vslab),
            "vx_count": s["vx_count"] / s["count"],
            "u": u[..., f],
            "T": T,
            "sigma_kin": sig_k,
            "sigma_contact": sig_c,
            "sigma": sig,
            "sigma_xy": sig[..., a, f],
            "sigma_yy": sig[..., a, a],
        }
        out["sqrtT"] = np.sqrt(T)
    return out


QUANTITY_NAMES = ("nu", "nu_all", "n", "vx_count", "u", "T", "sqrtT", "sigma_kin", "sigma_contact", "sigma",
                  "sigma_xy", "sigma_yy")
SCALARS = ("nu", "nu_all", "n", "vx_count", "u", "T", "sqrtT", "sigma_xy", "sigma_yy")


class Profiles:
    """Binned DEM profiles with block-averaged standard errors.

    Attributes: ``y`` (bin centres, in the simulation's coordinates), ``edges``, ``area``,
    and for each of ``nu``, ``u``, ``T``, ``sigma_xy`` (x-traction on planes of constant y),
    ``sigma_yy`` the mean profile and its standard error (``se('T')``).  ``sigma`` is the full
    3x3 tensor per bin (``sigma_kin`` and ``sigma_contact`` its parts).  Profiles merge by
    adding sums: ``a.merge(b)`` (or ``a + b``).
    """

    #: The scalar profiles that files store beside the sums (:mod:`comparison.measure.store`).
    SCALARS = SCALARS

    def __init__(self, edges, area, sums: dict, block_steps, settings: dict, meta: dict | None = None):
        self.edges = np.asarray(edges, dtype=float)
        self.area = float(area)
        self.sums = {k: np.asarray(v, dtype=float) for k, v in sums.items()}
        self.block_steps = np.asarray(block_steps, dtype=np.int64).reshape(-1, 2)
        self.settings = dict(settings)
        self.meta = dict(meta or {})
        self._values = None
        self._se = None

    @property
    def y(self):
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    @property
    def bin_width(self):
        return float(self.edges[1] - self.edges[0])

    @property
    def n_blocks(self):
        return len(self.block_steps)

    @property
    def n_frames(self):
        return int(self.sums["n_frames"].sum())

    @property
    def has_stress(self):
        return bool(self.sums["n_contact_frames"].sum() > 0)

    def __repr__(self):
        return (f"Profiles(bins={len(self.y)}, bin_width={self.bin_width:g}, frames={self.n_frames}, "
                f"blocks={self.n_blocks}, steps={int(self.block_steps[0, 0])}..{int(self.block_steps[-1, 1])})")

    def _q(self, s):
        return quantities(s, self.edges, self.area, self.settings["axis"], self.settings["flow"])

    def _compute(self):
        if self._values is None:
            total = {k: v.sum(axis=0) for k, v in self.sums.items()}
            self._values = self._q(total)
            self._se = blocking.blocked_se(self.sums, self._q)

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        if name in QUANTITY_NAMES:
            self._compute()
            return self._values[name]
        raise AttributeError(f"'Profiles' has no attribute {name!r}")

    def se(self, name: str):
        """Standard error of a profile (blocked, see :mod:`comparison.measure.blocking`)."""
        self._compute()
        if name not in self._se:
            raise ParameterError("name", name, f"must be one of {', '.join(sorted(self._se))}")
        return self._se[name]

    def check_stress(self):
        if not self.has_stress:
            raise NotComputedError("the contact stress", "extract with a contact dump (contacts.dump)")

    # ------------------------------------------------------------------ merging
    def compatible(self, other) -> None:
        if not isinstance(other, Profiles):
            raise ParameterError("other", type(other).__name__, "must be Profiles")
        if not (np.array_equal(self.edges, other.edges) and self.area == other.area
                and self.settings == other.settings):
            raise ParameterError("profiles", None, "differ in bin edges, box area or settings: cannot merge")

    def merge(self, other: "Profiles") -> "Profiles":
        """The profiles of both, as if extracted together (blocks concatenated)."""
        self.compatible(other)
        sums = {k: np.concatenate([self.sums[k], other.sums[k]]) for k in self.sums}
        steps = np.concatenate([self.block_steps, other.block_steps])
        meta = dict(self.meta)
        meta["sources"] = list(self.meta.get("sources", [])) + list(other.meta.get("sources", []))
        return Profiles(self.edges, self.area, sums, steps, self.settings, meta)

    __add__ = merge

    # ------------------------------------------------------------------ checks
    def centre_profiles(self) -> dict:
        """Number density and mean flow velocity of the flowing-sphere centres, binned as
        LAMMPS's ``fix ave/chunk`` bins them: on the chunk edges when they were given, else on
        the profile's bins.  Returns ``coord, n, vx, n_se``."""
        edges = np.asarray(self.meta.get("chunk_edges") or [], dtype=float)
        if edges.size > 1 and self.sums["chunk_count"].shape[-1] == edges.size - 1:
            ck, cv = "chunk_count", "chunk_vx"
        else:
            edges, ck, cv = self.edges, "count", "vx_count"
        vol = self.area * (edges[1] - edges[0])

        def q(s):
            nf = np.asarray(s["n_frames"], dtype=float)[..., None]
            with np.errstate(invalid="ignore", divide="ignore"):
                return {"n": s[ck] / (nf * vol), "vx": s[cv] / s[ck]}

        tot = q({k: self.sums[k].sum(axis=0) for k in ("n_frames", ck, cv)})
        se = blocking.blocked_se({k: self.sums[k] for k in ("n_frames", ck, cv)}, q)
        return {"coord": 0.5 * (edges[1:] + edges[:-1]), "n": tot["n"], "vx": tot["vx"], "n_se": se["n"],
                "vx_se": se["vx"]}

    def particle_volume(self) -> float:
        """Mean volume of all spheres inside the bins, per frame (from the slab volumes)."""
        return float(self.sums["vol_all"].sum() / self.n_frames)

    def sphere_volume(self) -> float:
        """Mean volume of all spheres per frame, from their radii alone."""
        return float(self.sums["sphere_volume"].sum() / self.n_frames)

    # ------------------------------------------------------------------ output
    def table(self, names=("nu", "u", "T", "sigma_xy", "sigma_yy")) -> list[dict]:
        self._compute()
        rows = []
        for i, y in enumerate(self.y):
            row = {"y": float(y)}
            for n in names:
                row[n] = finite(self._values[n][i])
                row[n + "_se"] = finite(self._se[n][i])
            rows.append(row)
        return rows

    def to_hdf5(self, path, attrs: dict | None = None, scene=None):
        """Write to ``path`` atomically (a temporary name, then a rename), naming the scene."""

        write_profiles(self, path, attrs or {}, scene=scene)

    @classmethod
    def from_hdf5(cls, path) -> "Profiles":
        return cls(**read_profiles(path))

    def plot(self, names=("nu", "u", "sqrtT"), ax=None):
        """Profiles against y with error bars; returns the matplotlib Axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 4))
        for n in names:
            ax.errorbar(self.y, getattr(self, n), yerr=self.se(n), fmt=".", capsize=2, label=n)
        ax.set_xlabel("y / d")
        ax.legend()
        return ax

