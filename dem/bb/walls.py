"""Bumpy walls: a layer of spheres identical to the flowing ones, glued to a plane.

Bumpiness and spacing (Berzi & Jenkins 2015, Sec. I): ``sin(psi) = (d + l)/(2 d)``.

*Mean spacing of a random array.*  ``l`` is defined through the areal number density of wall
spheres, ``n = 1/(d + l)^2``: a random array with mean spacing ``l`` has as many spheres per
unit area as the square array whose neighbours are ``l`` apart.  For ``psi = pi/4`` this is
``l = (sqrt 2 - 1) d`` and ``n = 1/2`` per d^2.  The realised density is ``N/A`` with
``N = round(n A)``; :func:`realised_psi` turns it back into a bumpiness.

*Holes.*  A flowing sphere can reach the plane the wall spheres are glued to (which lies d/2
below their centres) only by getting its centre down to the plane of the wall-sphere centres,
and that needs an empty circle of radius >= d in that plane.  A plain random array at
``n = 1/2`` has such holes.  Both layouts built here have none: every Delaunay circumradius of
the centres (the radius of the largest empty circle) stays below ``HOLE_MAX * d``.  So no
flowing sphere can touch the plane (it would need an overlap of ``(1 - HOLE_MAX) d`` with the
wall spheres), the plane carries exactly zero share of the load, and it need not be modelled:
the wall is its spheres.  The run checks this every output step (column ``n_escaped`` of
``walls.dat``: flowing spheres whose centre is beyond a wall's centre plane; always 0).

Layouts:

* ``random``: random sequential adsorption at density n (hard disks of diameter d, uniform
  at random), then only the holes wider than ``HOLE_MAX d`` are closed, by moving the three
  spheres around each such hole a little towards its centre (hard core kept).  Everything
  else keeps the randomness of the adsorption.
* ``regular``: the hexagonal array at density n (holes of radius 0.62 (d + l)).
* ``square``: the square array.  By density (or spacing) at psi = pi/4 its holes have radius
  exactly d, so spheres fall through; by the resting angle it is the touching array (holes of
  radius 0.71 d), which a sphere cannot pass.

*Conventions* (``psi_convention``; ``sin psi = (d + l)/(2 d)`` is a construction of disks in a
row, and a plane of spheres needs a rule for what ``d + l`` is):

* ``density`` (default): the areal density ``n = 1/(d + l)^2`` as above;
* ``spacing``: the nearest-neighbour distance of the array is ``d + l = 2 d sin psi``;
* ``resting``: a sphere resting in a hole of the array touches its wall spheres at angle psi
  from the wall normal: the hole's circumradius is ``d sin psi`` (hexagonal spacing
  ``sqrt(3) d sin psi``, square ``sqrt(2) d sin psi``).

:func:`realised_psis` measures a built array by all three (the random layout: mean
nearest-neighbour distance and mean hole circumradius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from theory.kit.errors import ParameterError

#: Largest allowed empty circle in the plane of the wall-sphere centres, in units of d.
HOLE_MAX = 0.95
#: Highest area fraction of wall-sphere cross-sections for the random layout: random
#: sequential adsorption jams at 0.547; we stay clear of it.
RANDOM_PHI_MAX = 0.50
#: Relaxation of the holes: step size (fraction of the distance to the hole centre) and cap.
#: Monte Carlo sweeps that randomise the array from the hexagonal one.
RANDOM_SWEEPS = 40


def spacing_from_psi(psi: float) -> float:
    """Mean spacing l/d of wall spheres for bumpiness psi: sin(psi) = (1 + l)/2."""
    return 2.0 * math.sin(psi) - 1.0


def density_from_psi(psi: float) -> float:
    """Wall spheres per unit area d^2: n = 1/(d + l)^2."""
    return 1.0 / (2.0 * math.sin(psi)) ** 2


def realised_psi(n_spheres: int, area: float) -> float:
    """Bumpiness of an array of n_spheres on area (d^2): sin psi = (d + l)/2d, n = 1/(d+l)^2."""
    s = 1.0 / (2.0 * math.sqrt(n_spheres / area))
    return math.asin(min(1.0, s))


@dataclass(frozen=True)
class WallArray:
    """Centres (x, z) of one wall's spheres in a periodic Lx x Lz cell, in units of d."""

    xz: np.ndarray
    Lx: float
    Lz: float
    layout: str

    @property
    def n(self) -> int:
        return len(self.xz)

    @property
    def density(self) -> float:
        return self.n / (self.Lx * self.Lz)

    @property
    def psi(self) -> float:
        return realised_psi(self.n, self.Lx * self.Lz)

    def largest_hole(self) -> float:
        return float(np.max(circumradii(self.xz, self.Lx, self.Lz)))

    def min_distance(self) -> float:
        return float(_min_pair_distance(self.xz, self.Lx, self.Lz))


def _tile(xz, Lx, Lz):
    shifts = np.array([(i * Lx, k * Lz) for i in (-1, 0, 1) for k in (-1, 0, 1)])
    return (xz[None, :, :] + shifts[:, None, :]).reshape(-1, 2)


def _triangles(xz, Lx, Lz):
    """Delaunay triangles of the periodic point set whose circumcentre lies in the cell."""
    from scipy.spatial import Delaunay

    pts = _tile(xz, Lx, Lz)
    tri = Delaunay(pts)
    a, b, c = (pts[tri.simplices[:, k]] for k in range(3))
    cc, R = _circumcircle(a, b, c)
    inside = (cc[:, 0] >= 0) & (cc[:, 0] < Lx) & (cc[:, 1] >= 0) & (cc[:, 1] < Lz)
    return tri.simplices[inside] % len(xz), cc[inside], R[inside], pts, tri.simplices[inside]


def _circumcircle(a, b, c):
    ax, ay = a[:, 0], a[:, 1]
    bx, by = b[:, 0], b[:, 1]
    cx, cy = c[:, 0], c[:, 1]
    dd = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    dd = np.where(np.abs(dd) < 1e-300, 1e-300, dd)
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / dd
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / dd
    cc = np.stack([ux, uy], axis=1)
    return cc, np.hypot(ax - ux, ay - uy)


def circumradii(xz, Lx, Lz) -> np.ndarray:
    """Radii of the empty circles of the Delaunay triangulation (the holes of the array)."""
    return _triangles(np.asarray(xz, float), Lx, Lz)[2]


def _min_pair_distance(xz, Lx, Lz):
    from scipy.spatial import cKDTree

    tree = cKDTree(np.mod(xz, [Lx, Lz]), boxsize=[Lx, Lz])
    dist, _ = tree.query(np.mod(xz, [Lx, Lz]), k=2)
    return dist[:, 1].min()


def random_sequential_adsorption(n, Lx, Lz, rng, max_tries=2_000_000):
    """Random sequential adsorption of n disks of diameter 1 in a periodic Lx x Lz cell."""
    cell = 1.0
    ncx, ncz = max(1, int(Lx // cell)), max(1, int(Lz // cell))
    grid: dict[tuple[int, int], list[int]] = {}
    pts = np.empty((n, 2))
    k = tries = 0
    while k < n:
        tries += 1
        if tries > max_tries:
            raise ParameterError("psi", None, "random wall array too dense to build by random adsorption")
        p = rng.random(2) * [Lx, Lz]
        ix, iz = int(p[0] / Lx * ncx) % ncx, int(p[1] / Lz * ncz) % ncz
        ok = True
        for dx in (-1, 0, 1):
            for dz in (-1, 0, 1):
                for j in grid.get(((ix + dx) % ncx, (iz + dz) % ncz), ()):
                    dvec = p - pts[j]
                    dvec -= np.round(dvec / [Lx, Lz]) * [Lx, Lz]
                    if dvec @ dvec < 1.0:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            pts[k] = p
            grid.setdefault((ix, iz), []).append(k)
            k += 1
    return pts


def _push_apart(xz, Lx, Lz, dmin=1.0):
    from scipy.spatial import cKDTree

    for _ in range(200):
        xz = np.mod(xz, [Lx, Lz])
        tree = cKDTree(xz, boxsize=[Lx, Lz])
        pairs = tree.query_pairs(dmin * (1 - 1e-12), output_type="ndarray")
        if len(pairs) == 0:
            return xz
        dvec = xz[pairs[:, 0]] - xz[pairs[:, 1]]
        dvec -= np.round(dvec / [Lx, Lz]) * [Lx, Lz]
        dist = np.linalg.norm(dvec, axis=1)
        push = (dmin * (1 + 1e-9) - dist)[:, None] / 2 * dvec / dist[:, None]
        np.add.at(xz, pairs[:, 0], push)
        np.add.at(xz, pairs[:, 1], -push)
    return np.mod(xz, [Lx, Lz])


def _local_ok(xz, i, p, Lx, Lz, tree_pts, hole_max):
    """Whether centre i may move to p: hard core kept, and no hole near its old or new place
    is as wide as hole_max (Delaunay triangulation of the neighbourhood, in unwrapped
    coordinates about p)."""
    from scipy.spatial import Delaunay

    box = np.array([Lx, Lz])
    d = xz - p
    d -= np.round(d / box) * box
    r2 = np.einsum("ij,ij->i", d, d)
    r2[i] = np.inf
    if r2.min() < 1.0:
        return False
    old = xz[i] - p
    old -= np.round(old / box) * box
    near = np.flatnonzero(r2 < 4.5**2)
    local = np.vstack([d[near], [[0.0, 0.0]]])
    tri = Delaunay(local)
    s = tri.simplices
    cc, R = _circumcircle(local[s[:, 0]], local[s[:, 1]], local[s[:, 2]])
    close = (np.hypot(cc[:, 0], cc[:, 1]) < 2.0) | (np.hypot(cc[:, 0] - old[0], cc[:, 1] - old[1]) < 2.0)
    return not np.any(R[close] >= hole_max)


def random_array(n_spheres: int, Lx: float, Lz: float, rng: np.random.Generator,
                 hole_max: float = HOLE_MAX, sweeps: int = RANDOM_SWEEPS) -> WallArray:
    """Random array: hard disks of diameter d with no hole as wide as hole_max.

    A Monte Carlo sample of that ensemble: ``sweeps`` sweeps of random single-disk moves from
    the hexagonal array of the same density (``regular_array``), each move accepted only if
    the hard core holds and no hole near the disk reaches ``hole_max``.
    """
    from scipy.spatial import QhullError

    xz = np.array(_hex(n_spheres, Lx, Lz), dtype=float)
    box = np.array([Lx, Lz])
    step = 0.3
    try:
        for _ in range(sweeps):
            for i in rng.permutation(len(xz)):
                p = np.mod(xz[i] + step * (rng.random(2) * 2 - 1), box)
                if _local_ok(xz, i, p, Lx, Lz, None, hole_max):
                    xz[i] = p
    except QhullError:  # too few spheres around a moved one to triangulate: a cell far too small
        raise ParameterError("wall_area", round(Lx * Lz, 6),
                             f"too small for a random array at this psi: {n_spheres} spheres on {Lx:.3g} x {Lz:.3g} "
                             "d are too few to randomise; use a larger wall_area (16 d^2 works at psi = pi/4) or "
                             "wall_layout = 'regular'") from None
    wall = WallArray(np.mod(xz, box), Lx, Lz, "random")
    if wall.largest_hole() >= hole_max or wall.min_distance() < 1.0 - 1e-9:  # a cell too small for psi
        raise ParameterError("wall_area", round(Lx * Lz, 6),
                             f"too small for a random array at this psi: {n_spheres} spheres on {Lx:.3g} x {Lz:.3g} "
                             f"d, closest centres {wall.min_distance():.3g} d apart (at least 1 needed), widest hole "
                             f"{wall.largest_hole():.3g} d (below {hole_max:g} needed); use a larger wall_area (16 d^2 "
                             "works at psi = pi/4) or wall_layout = 'regular'")
    return wall


def hex_order(wall: WallArray) -> float:
    """|<psi_6>|: 1 for the hexagonal array, near 0 for a disordered one (6 nearest neighbours)."""
    from scipy.spatial import cKDTree

    box = np.array([wall.Lx, wall.Lz])
    tree = cKDTree(wall.xz, boxsize=box)
    _, idx = tree.query(wall.xz, k=7)
    d = wall.xz[idx[:, 1:]] - wall.xz[:, None, :]
    d -= np.round(d / box) * box
    theta = np.arctan2(d[..., 1], d[..., 0])
    return float(abs(np.exp(6j * theta).mean()))


def _hex(N, Lx, Lz):
    nx, nz = _HEX_SHAPES[(N, Lx, Lz)]
    a = Lx / nx
    ii, kk = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    x = (ii + 0.5 * (kk % 2) + 0.25) * a
    z = (kk + 0.5) * a * math.sqrt(3.0) / 2.0
    return np.stack([x.ravel(), z.ravel()], axis=1)


_HEX_SHAPES: dict = {}


def _hex_cell(n_target: float, area: float):
    """(nx, nz, Lx, Lz) of the nearly square hexagonal cell with about n_target sites."""
    best = None
    for nz in range(2, 400, 2):  # rows; even so that the array is periodic in z
        nx = max(1, round(n_target / nz))
        N = nx * nz
        a = math.sqrt(2.0 * area / (math.sqrt(3.0) * N))
        Lx, Lz = nx * a, nz * a * math.sqrt(3.0) / 2.0
        score = 50 * abs(N - round(n_target)) / n_target + (abs(math.log(Lx / Lz)) if Lx / Lz < 2 and Lz / Lx < 2 else 10)
        if best is None or score < best[0]:
            best = (score, nx, nz, Lx, Lz)
    _, nx, nz, Lx, Lz = best
    _HEX_SHAPES[(nx * nz, Lx, Lz)] = (nx, nz)
    return nx, nz, Lx, Lz


def regular_array(n_target: float, area: float) -> WallArray:
    """Hexagonal array with about n_target spheres on a nearly square cell of the given area."""
    nx, nz, Lx, Lz = _hex_cell(n_target, area)
    return WallArray(_hex(nx * nz, Lx, Lz), Lx, Lz, "regular")


def lattice_spacing(psi: float, layout: str, convention: str) -> float:
    """Nearest-neighbour distance a/d of a hexagonal ("regular") or square array realising
    psi by the convention (module docstring)."""
    sin = math.sin(psi)
    if convention == "spacing":
        return 2.0 * sin
    if convention == "resting":
        return (math.sqrt(3.0) if layout == "regular" else math.sqrt(2.0)) * sin
    n = density_from_psi(psi)
    return math.sqrt(2.0 / (math.sqrt(3.0) * n)) if layout == "regular" else 1.0 / math.sqrt(n)


def _check_lattice(psi: float, layout: str, convention: str, where: str = "") -> None:
    a = lattice_spacing(psi, layout, convention)
    hole = a / (math.sqrt(3.0) if layout == "regular" else math.sqrt(2.0))
    what = f"wall_layout = '{layout}', psi_convention = '{convention}'"
    if a < 1.0 - 1e-9:
        raise ParameterError("psi", psi, f"too small for {what}: neighbouring wall spheres {a:.3f} d apart "
                             "would overlap", where)
    if hole >= HOLE_MAX:
        raise ParameterError("psi", psi, f"too large for {what}: holes of radius {hole:.3f} d let flowing "
                             f"spheres through (limit {HOLE_MAX} d)", where)


def check_bumpiness(psi: float, layout: str, where: str = "", convention: str | None = None) -> None:
    """Refuse bumpiness values for which the layout cannot be built without wide holes."""
    if layout == "square" or (convention or "density") != "density":
        return _check_lattice(psi, layout, convention or "density", where)
    n = density_from_psi(psi)
    if layout == "random":
        phi = n * math.pi / 4
        if phi > RANDOM_PHI_MAX:
            raise ParameterError("psi", psi, f"too small for a random wall array (area fraction {phi:.2f} > "
                                 f"{RANDOM_PHI_MAX}); need psi >= {math.asin(0.5 / math.sqrt(RANDOM_PHI_MAX * 4 / math.pi)):.3f} "
                                 "or wall_layout = 'regular'", where)
    if n > 2 / math.sqrt(3) * 1.000001:
        raise ParameterError("psi", psi, "below the touching hexagonal array (psi >= 0.433 needed)", where)
    # hexagonal holes have radius a/sqrt(3) with a^2 = 2/(sqrt(3) n)
    hex_hole = math.sqrt(2 / (math.sqrt(3) * n)) / math.sqrt(3)
    limit = HOLE_MAX if layout == "regular" else 0.95 * HOLE_MAX
    if hex_hole > limit:
        psi_max = math.asin(0.5 * limit * math.sqrt(3) * math.sqrt(math.sqrt(3) / 2))
        raise ParameterError("psi", psi, f"too large: flowing spheres would pass through the wall array "
                             f"(psi <= {psi_max:.3f} for wall_layout = '{layout}')", where)


def _hex_cell_of_length(n_target: float, area: float, length: float):
    """(nx, nz, Lx, Lz) of the hexagonal cell of exactly the given area with about n_target
    sites (within 5 %) and a length Lx in x of at least the given length, as near it as whole
    rows allow."""
    best = None
    for nz in range(2, 400, 2):  # even rows: periodic in z
        for nx in {max(1, math.floor(n_target / nz)), max(1, math.ceil(n_target / nz))}:
            a = math.sqrt(2.0 * area / (math.sqrt(3.0) * nx * nz))
            short = nx * a < length * (1 - 1e-12)
            score = abs(nx * a - length) / length + (5 if short else 0) + \
                (0 if abs(nx * nz - n_target) <= 0.05 * n_target else 10)
            if best is None or score < best[0]:
                best = (score, nx, nz, nx * a, nz * a * math.sqrt(3.0) / 2.0)
    _, nx, nz, Lx, Lz = best
    _HEX_SHAPES[(nx * nz, Lx, Lz)] = (nx, nz)
    return nx, nz, Lx, Lz


def lattice_array(psi: float, layout: str, convention: str, area: float, length: float | None) -> WallArray:
    """A hexagonal or square array of the spacing the convention gives for psi, on the cell of
    whole lattice steps nearest the area (and the length in x, when given; else nearly square)."""
    a = lattice_spacing(psi, layout, convention)
    step_z = a * math.sqrt(3.0) / 2.0 if layout == "regular" else a
    Lx_t = length if length is not None else math.sqrt(area)
    nx = max(1, math.ceil(Lx_t / a - 1e-9) if length is not None else round(Lx_t / a))
    nz = max(2, round(area / Lx_t / step_z))
    if layout == "regular":
        nz += nz % 2  # even rows: periodic in z
    ii, kk = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    shift = 0.5 * (kk % 2) if layout == "regular" else 0.0
    x = (ii + shift + 0.25) * a
    z = (kk + 0.5) * step_z
    return WallArray(np.stack([x.ravel(), z.ravel()], axis=1), nx * a, nz * step_z, layout)


def realised_psis(wall: WallArray) -> dict:
    """The bumpiness of a built array by each convention, radians: "density" from N/A,
    "spacing" from the mean nearest-neighbour distance, "resting" from the mean circumradius
    of the holes (Delaunay triangles; 1 d or more: spheres pass, reported as pi/2)."""
    from scipy.spatial import cKDTree

    box = np.array([wall.Lx, wall.Lz])
    dist, _ = cKDTree(np.mod(wall.xz, box), boxsize=box).query(np.mod(wall.xz, box), k=2)
    nn = float(dist[:, 1].mean())
    hole = float(np.mean(circumradii(wall.xz, wall.Lx, wall.Lz)))
    return {"density": wall.psi, "spacing": math.asin(min(1.0, nn / 2.0)),
            "resting": math.asin(min(1.0, hole)), "nearest_neighbour": nn, "mean_hole_radius": hole,
            "largest_hole_radius": wall.largest_hole()}


def cell_problem(wall: WallArray) -> str | None:
    """Why a hexagonal array is not a wall, or None: spheres closer than d (to a neighbour or to
    their own periodic image), or a hole as wide as HOLE_MAX."""
    closest = min(wall.Lx, wall.Lz, wall.min_distance() if wall.n > 1 else math.inf)
    if closest < 1.0 - 1e-9:
        return (f"{wall.n} wall spheres on its periodic cell of {wall.Lx:.3g} x {wall.Lz:.3g} d would overlap "
                f"(centres {closest:.3g} d apart, at least 1 d needed)")
    hole = wall.largest_hole()
    if hole >= HOLE_MAX:
        return f"its wall array would have a hole of {hole:.3g} d, as wide as the limit {HOLE_MAX:g} d or wider"
    return None


def check_cell(wall: WallArray, where: str = "") -> None:
    """Refuse the hexagonal array that both density layouts start from when it is no wall
    (milliseconds, before any Monte Carlo); the random layout may still be refused after its
    Monte Carlo (:func:`random_array`)."""
    problem = cell_problem(wall)
    if problem is not None:
        raise ParameterError("wall_area", round(wall.Lx * wall.Lz, 6), f"too small: {problem}; use a larger "
                             "wall_area (16 d^2 works at psi = pi/4)", where)


def build_walls(psi: float, wall_area: float, layout: str, seed: int, convention: str | None = None,
                length: float | None = None):
    """The two wall arrays (bottom, top) on the periodic cell (Lx, Lz) that they share.

    By density (the default convention) every layout but the square one uses the hexagonal
    cell with about n A sites (n from psi) on exactly the given area, nearly square or of the
    given length, so the realised density is that of a whole number of spheres on that area.
    The square layout and the other conventions fix the lattice spacing and take the cell of
    whole lattice steps nearest the area.
    """
    convention = convention or "density"
    check_bumpiness(psi, layout, convention=convention)
    if layout == "square" or convention != "density":
        bottom = lattice_array(psi, layout, convention, wall_area, length)
        a = lattice_spacing(psi, layout, convention)
        shift = [0.37 * a, 0.5 * a] if layout == "square" else [0.37 * a, a / math.sqrt(3.0)]
        top = WallArray(np.mod(bottom.xz + shift, [bottom.Lx, bottom.Lz]), bottom.Lx, bottom.Lz, layout)
        return bottom, top
    n_target = density_from_psi(psi) * wall_area
    if length is None:
        bottom = regular_array(n_target, wall_area)
    else:
        nx, nz, Lx, Lz = _hex_cell_of_length(n_target, wall_area, length)
        bottom = WallArray(_hex(nx * nz, Lx, Lz), Lx, Lz, "regular")
    check_cell(bottom)
    if layout == "regular":
        # the top array is shifted by a part of a lattice step, so the walls are not in registry
        top = WallArray(np.mod(bottom.xz + [0.37 * bottom.Lx / 3, 0.5 * bottom.Lz / 3], [bottom.Lx, bottom.Lz]),
                        bottom.Lx, bottom.Lz, "regular")
        return bottom, top
    rng = np.random.default_rng(seed)
    return (random_array(bottom.n, bottom.Lx, bottom.Lz, rng),
            random_array(bottom.n, bottom.Lx, bottom.Lz, rng))
