"""The LAMMPS deck for one scene: plane shear between bumpy walls at fixed pressure.

:func:`plan` turns a scene into the numbers of a run (geometry, contact model, output
intervals); :func:`render_deck` writes them as a deck that reads like one written by hand (a
block of ``index`` variables under banner comments, then the commands that use them, with
explicit conditional blocks generated here, not text substitution); :func:`write_deck` lays
out a run folder with ``scene.toml``, ``walls.data`` (the box and the glued wall spheres) and
``deck.in``.  The deck runs as it is: ``mpirun -np 2 lmp -in deck.in`` in the run folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dem import contact
from dem import deckblocks as blocks
from dem.bb import walls
from dem.deckblocks import (  # noqa: F401  (dem.bb.deck's names for the run folder)
    CONTROL_SHORT_TRIES,
    CONTROL_SLEEP_LONG,
    CONTROL_SLEEP_SHORT,
    CONTROL_TRIES,
    banner,
    number,
    resolve_folder,
    run_folder_name,
)
from theory.kit.errors import ParameterError
from theory.kit.scene import DemSettings, Scene

#: Volume fraction of the dilute random insertion of the flowing spheres.
INSERT_FRACTION = 0.25
#: Durations, in d (rho/p)^(1/2).
T_PREP = 10.0          # compaction at rest for H <= H_PREP; beyond, see prep_time()
H_PREP = 10.0
T_SHEAR_HAND = 50.0    # shear before production when the deck runs by hand
T_SEGMENT = 1.0        # between restart files and control checks
T_WALLS = 0.05         # averaging interval of a walls.dat row
T_DUMP = 2.0           # between dump frames
CHUNK_EVERY = 10       # steps between samples of the binned averages
CHUNK_WIDTH = 0.2      # bin width in y, d
#: The top wall: one rigid body, x velocity held (U in shear), free in y, no rotation.
TOP_WALL_FIX = "fix             top_wall top rigid/nve single force * off on off torque * off off off"
#: Before each segment of shear and production: the wall's x image flags back to 0 (see the
#: deck's walls section), the body made again.
REMAKE_TOP_WALL = ["unfix           top_wall                     # x image flags back to 0 (walls section)",
                   "set             group top image 0 NULL 0",
                   TOP_WALL_FIX]
#: Extra room above the top wall at insertion, d (the layer dilates under shear).
HEADROOM = 4.0


@dataclass(frozen=True)
class Plan(blocks.DeckPlan):
    Lx: float
    Lz: float
    bottom: walls.WallArray
    top: walls.WallArray
    n_flow: int
    y_top0: float
    y_ins_lo: float
    y_ins_hi: float
    ylo: float
    yhi: float
    n_walls: int
    n_seg: int
    n_dump: int
    t_prep: float = T_PREP

    @property
    def wall_area(self) -> float:
        return self.Lx * self.Lz

    @property
    def n_wall(self) -> int:
        return self.bottom.n + self.top.n

    @property
    def mu_wall(self) -> float | None:
        """Friction of flow-wall contacts when the scene sets it apart from mu, else None."""
        return self.dem.mu_wall

    @property
    def wall_frictional(self) -> bool:
        return bool(self.scene.mu if self.mu_wall is None else self.mu_wall)

    @property
    def rotation(self) -> bool:
        """Whether any contact has friction, so that the spheres' spins matter (and are dumped)."""
        return self.frictional or self.wall_frictional


def _dem(scene: Scene) -> DemSettings:
    return scene.dem if scene.dem is not None else DemSettings()


#: Plans of the scenes planned last, by scene hash (a plan is a function of the scene alone):
#: a scene checked up front (validate) is not planned again by its deck stage and its run.
_PLANS: dict[str, Plan] = {}
PLANS_KEPT = 4


def plan(scene: Scene) -> Plan:
    """The numbers of a BB run for a scene (two bumpy walls).  Refuses, with a
    ParameterError, a scene whose walls cannot be built (the wall arrays are built here)."""
    p = _PLANS.get(scene.hash)
    if p is None:
        p = _plan(scene)
        while len(_PLANS) >= PLANS_KEPT:
            _PLANS.pop(next(iter(_PLANS)))
        _PLANS[scene.hash] = p
    # the hash leaves out what does not change the run (the name, the description), which the
    # deck's comments show: the plan is of this very scene
    return p if p.scene == scene else dataclasses.replace(p, scene=scene)


def plan_in(scene: Scene, folder) -> Plan:
    """The plan of a scene whose deck a folder already holds (``shearband dem deck``): the walls
    read back from its walls.data instead of built again (no Monte Carlo), when its scene.toml
    is the scene's and its deck.in and walls.data are exactly what that plan renders; else
    :func:`plan`."""
    folder = Path(folder)
    try:
        if Scene.load(folder / "scene.toml").hash != scene.hash:
            return plan(scene)
        data, deck = (folder / "walls.data").read_text(), (folder / "deck.in").read_text()
        p = _plan(scene, _walls_from_data(data, _dem(scene).wall_layout))
    except (OSError, ValueError, IndexError, ParameterError):
        return plan(scene)
    if render_walls_data(p) != data or render_deck(p) != deck:
        return plan(scene)
    return p


def _walls_from_data(text: str, layout: str) -> tuple:
    """The two wall arrays of a walls.data (render_walls_data's layout: box lines, then the
    spheres of type 2, bottom, and 3, top)."""
    lines = text.splitlines()
    box = {ln.split()[2]: float(ln.split()[1]) for ln in lines if ln.endswith(("xlo xhi", "zlo zhi"))}
    atoms = lines[lines.index("Atoms # sphere") + 2:]
    xz = {2: [], 3: []}
    for ln in atoms:
        k, typ, _, _, x, _, z = ln.split()
        xz[int(typ)].append((float(x), float(z)))
    return tuple(walls.WallArray(np.array(xz[t], dtype=float).reshape(-1, 2), box["xlo"], box["zlo"], layout)
                 for t in (2, 3))


def _plan(scene: Scene, wall_arrays: tuple | None = None) -> Plan:
    if scene.case != "BB":
        raise ParameterError("case", scene.case, "is not the BB deck's case (two bumpy walls; H sets the hold-up): "
                             "dem.cases.case_of gives each case its deck")
    dem = _dem(scene).validate()
    bottom, top = wall_arrays or walls.build_walls(scene.psi, dem.wall_area, dem.wall_layout, scene.seed,
                                                   dem.psi_convention, dem.wall_length)
    Lx, Lz = bottom.Lx, bottom.Lz
    area = Lx * Lz
    n_flow = max(1, round(scene.H * area))
    h_ins = n_flow * contact.SPHERE_MASS / (INSERT_FRACTION * area)
    y_ins_lo = 1.0
    y_ins_hi = y_ins_lo + h_ins
    y_top0 = y_ins_hi + 1.0
    numbers = blocks.contact_numbers(scene, dem)
    n_walls, n_seg, n_dump = intervals(numbers["dt"])
    return Plan(scene=scene, dem=dem, **numbers, Lx=Lx, Lz=Lz, bottom=bottom, top=top, n_flow=n_flow,
                y_top0=y_top0, y_ins_lo=y_ins_lo, y_ins_hi=y_ins_hi, ylo=-2.0, yhi=y_top0 + HEADROOM + 2.0,
                n_walls=n_walls, n_seg=n_seg, n_dump=n_dump, t_prep=prep_time(scene.H))


def prep_time(H: float) -> float:
    """Preparation at rest, ``T_PREP max(1, 2 H/H_PREP - 1)``: the top wall falls through the
    dilute insertion, a height that grows as H, at about 1.5 d per time unit, and rebounds from
    the packing for about as long again.  Measured at H = 40 (two runs, walls.dat): landing at
    t = 35, rebound to a gap 6.7 d wider at t = 52, settled at t = 70; this gives 70.  H <= 10
    keeps 10."""
    return T_PREP * max(1.0, 2.0 * H / H_PREP - 1.0)


def intervals(dt: float) -> tuple[int, int, int]:
    """Steps per walls.dat row, per segment and between dump frames (the deck computes the
    same from dt): the row a multiple of CHUNK_EVERY, segment and frame multiples of the row."""
    n_walls = CHUNK_EVERY * max(1, round(T_WALLS / dt / CHUNK_EVERY))
    return n_walls, n_walls * round(T_SEGMENT / T_WALLS), n_walls * round(T_DUMP / T_WALLS)


def render_walls_data(p: Plan) -> str:
    """LAMMPS data file (atom_style sphere): the box and the wall spheres of types 2 and 3."""
    lines = [f"shearband walls: {p.bottom.layout} arrays, psi = {p.scene.psi!r}, "
             f"realised psi = {p.bottom.psi!r} (bottom) {p.top.psi!r} (top)", "",
             f"{p.n_wall} atoms", "3 atom types", "",
             f"0.0 {number(p.Lx)} xlo xhi", f"{number(p.ylo)} {number(p.yhi)} ylo yhi", f"0.0 {number(p.Lz)} zlo zhi", "",
             "Atoms # sphere", ""]
    k = 0
    for typ, arr, y in ((2, p.bottom, 0.0), (3, p.top, p.y_top0)):
        for x, z in arr.xz:
            k += 1
            lines.append(f"{k} {typ} 1.0 1.0 {float(x)!r} {float(y)!r} {float(z)!r}")
    return "\n".join(lines) + "\n"


def render_deck(p: Plan) -> str:
    """The deck text: the opening (every value a user may change an ``index`` variable), the
    walls and the flowing spheres, the measurements, the three phases."""
    s, d = p.scene, p.dem
    L = blocks.opening_lines(
        p,
        about=["shearband: steady plane shear of identical spheres between rigid bumpy walls",
               "at fixed pressure (Berzi & Jenkins 2015, Phys. Fluids 27, 033303)",
               f"scene {s.name or s.case} ({s.short_hash}): case {s.case}, U = {s.U!r}, H = {s.H!r}, "
               f"psi = {s.psi!r}, e = {s.e!r}, mu = {s.mu!r}"],
        units=["Atom types: 1 flowing, 2 bottom wall, 3 top wall."],
        phases=["Phases: preparation (compaction at rest), shear, production; by hand each",
                "phase lasts a fixed time, under `shearband dem run` the harness ends shear at",
                "steady state and production at the target standard error of s/p."],
        drive=("U", number(s.U), "top-wall velocity in x, (p/rho)^(1/2)"),
        load="load on the top wall per unit area",
        spheres=("n_flow", str(p.n_flow), f"flowing spheres: H {s.H!r} x wall area {p.wall_area!r}"),
        own=[("t_prep", number(p.t_prep), "preparation: compaction at rest"),
             ("t_shear", number(T_SHEAR_HAND), "shear before production (the harness ends it at steady state)"),
             ("t_prod", number(d.max_time), "production time limit"),
             ("t_walls", number(T_WALLS), "averaging interval of one row of walls.dat")],
        resume_phase="phase to continue: prep, shear or prod",
        collision_notes=[
            "# derived values: binary collision time of two flowing spheres (m_eff = pi/12) for the",
            "# linear spring-dashpot with the damping that LAMMPS's coeff_restitution gives,",
            f"# t_c = pi / (sqrt(kn/m_eff) sqrt(1 - zeta^2)), zeta = -ln e / sqrt(ln^2 e + pi^2)  (here {p.t_c!r})"],
        derived=[
            "# steps per walls.dat row (a multiple of 10), per segment (restart file, control check)",
            f"# and between dump frames; segments of {T_SEGMENT:g} and frames every {T_DUMP:g} time units",
            f"variable n_walls     equal {CHUNK_EVERY}*ternary(v_dt*{CHUNK_EVERY}<v_t_walls,"
            f"round(v_t_walls/v_dt/{CHUNK_EVERY}),1)  # here {p.n_walls}",
            f"variable n_seg       equal {round(T_SEGMENT / T_WALLS)}*v_n_walls                   # here {p.n_seg}",
            f"variable n_dump      equal {round(T_DUMP / T_WALLS)}*v_n_walls                   # here {p.n_dump}",
            "variable load        equal -v_p*lx*lz/count(top)      # per top-wall sphere, in y"])
    add = L.append

    L += banner("system: box and wall spheres from walls.data, flowing spheres at random")
    L += blocks.system_lines(
        "p f p", "vel yes", ["processors      * 1 *                  # split x and z only: the spheres fill a slab in y"],
        ["read_data       walls.data",
         f"region          insertion block INF INF {number(p.y_ins_lo)} {number(p.y_ins_hi)} INF INF units box",
         "create_atoms    1 random ${n_flow} ${seed} insertion overlap 1.0 maxtry 1000 units box"],
        "velocity        all set 0.0 0.0 0.0 units box")
    add("group           flow type 1")
    add("group           bottom type 2")
    add("group           top type 3")

    L += blocks.contact_lines(p, " exclude type 2 2 exclude type 3 3 exclude type 2 3")

    L += banner("walls: bottom frozen; top rigid, free in y under the load p A, x velocity set")
    add("fix             integrate flow nve/sphere")
    add("fix             bottom_wall bottom freeze")
    add("fix             top_load top addforce 0.0 v_load 0.0")
    add('if "${resume} == 0" then "velocity top set 0.0 0.0 0.0 units box"')
    add(TOP_WALL_FIX)
    add("# The moving top wall crosses the periodic x boundary U/Lx times per unit time.  LAMMPS")
    add("# keeps image flags in 10 bits (-512 .. 511) and fix rigid unwraps its body with them, so")
    add("# at the 512th crossing the body falls apart (\"Lost atoms\"; at U = 1 on a wall of")
    add("# 100 d^2, Lx = 7.6, after 3900 time units).  Before each segment of shear and production")
    add("# the wall's x image flags are set back to 0 (x is periodic, so no sphere moves) and the")
    add("# body is made again from its spheres, velocities included (`set image` with the fix in")
    add("# place crashes LAMMPS).")

    L += banner("measurements")
    add("variable        y_bottom  equal xcm(bottom,y)")
    add("variable        y_top     equal xcm(top,y)")
    add("variable        gap       equal v_y_top-v_y_bottom")
    add("variable        t         equal time")
    add("compute         ymin flow reduce min y")
    add("compute         ymax flow reduce max y")
    add("compute         vtop top reduce ave vx vy")
    add("variable        clear_bottom equal c_ymin-v_y_bottom")
    add("variable        clear_top    equal v_y_top-c_ymax")
    add("compute         ke_flow flow ke")
    L += blocks.overlap_lines(max_distance=True)
    add("# forces on the walls from the flowing spheres: fix freeze and fix addforce report the")
    add("# total force on their group before they change it")
    add(f"# sampled every {CHUNK_EVERY} steps (about t_c/5): each sample costs global sums over the ranks")
    add(f"fix             walls_out all ave/time {CHUNK_EVERY} $(v_n_walls/{CHUNK_EVERY}:%.0f) ${{n_walls}} v_t v_gap &")
    add("                f_top_load[1] f_top_load[2] f_top_load[3] &")
    add("                f_bottom_wall[1] f_bottom_wall[2] f_bottom_wall[3] &")
    add("                v_y_bottom v_y_top c_vtop[1] c_vtop[2] &")
    add('                ${wmode} walls.dat format " %20.15g" &')
    add('                title2 "# step time gap Ftop_x Ftop_y Ftop_z Fbot_x Fbot_y Fbot_z '
        'y_wall_bottom y_wall_top vtop_x vtop_y"')
    add("fix             diag_out all ave/time ${n_walls} 1 ${n_walls} v_t c_ke_flow v_overlap &")
    add("                v_clear_bottom v_clear_top ${wmode} diag.dat format \" %20.15g\" &")
    add('                title2 "# step time ke_flow max_overlap clear_bottom clear_top"')
    add("thermo          ${n_seg}")
    L += blocks.thermo_style_lines("step time v_gap f_top_load[1] f_top_load[2] c_ke_flow v_overlap cpu")
    add("# restart files at the end of every segment (the last step of each run).  The restart")
    add("# command writes them on a step on which LAMMPS rebuilds the neighbor lists, so the")
    add("# contact history goes into the file intact and stays intact; write_restart between")
    add("# runs would move atoms between processors without rebuilding the lists and reset or")
    add("# mix up the tangential history of contacts across processor and periodic boundaries.")
    add(blocks.SEGMENT_RESTART)
    add("# a resumed run goes on where the run that wrote its restart file went on after it (the")
    add("# segment loops' *_resume labels); production first sets up its dumps and averages")
    add(f'if {blocks.RESUMING_PRODUCTION} then "jump SELF prod_setup"')
    add('if "${resume} == 1" then "variable t_shear_end equal ${t_shear_start}+${t_shear}" &')
    add('                "jump SELF ${resume_phase}_resume"')

    L += banner("phase 1, preparation: compaction at rest under the load")
    add("label           prep")
    add(blocks.phase_mark("prep"))
    L += blocks.segment_loop_lines("prep", "$(time) < ${t_prep}", handshake=False)

    L += banner("phase 2, shear: the top wall moves at U")
    add("label           shear_start")
    add("unfix           top_wall")
    add("velocity        top set ${U} 0.0 0.0 units box")
    add(TOP_WALL_FIX)
    add("variable        t_shear_end equal $(time)+${t_shear}")
    add(blocks.phase_mark("shear"))
    L += blocks.segment_loop_lines("shear", "${steady} == 0 && $(time) < ${t_shear_end}", REMAKE_TOP_WALL)

    L += banner("phase 3, production: dumps, binned averages, wall forces")
    L += blocks.production_start_lines()
    L += blocks.sphere_dump_lines(p.rotation)
    if d.stresses:
        L += blocks.contact_dump_lines("n_dump")
    add(f"compute         bins flow chunk/atom bin/1d y 0.0 {number(CHUNK_WIDTH)} units box")
    add(f"fix             chunks_out flow ave/chunk {CHUNK_EVERY} $(v_n_dump/{CHUNK_EVERY}:%.0f) ${{n_dump}} bins &")
    add("                density/number vx ${wmode} chunks.dat format \" %20.15g\"")
    L += blocks.production_resume_lines(["production", "contacts"] if d.stresses else ["production"])
    L += blocks.segment_loop_lines("prod", "${stop} == 0 && $(time) < ${t_prod_end}", REMAKE_TOP_WALL)

    L += blocks.end_lines([
        "# After each segment of shear and production LAMMPS waits here until the harness has",
        "# written control.in for this very step (control_step), so the harness's decisions",
        "# (steady, stop) are taken from the data up to this step and the run does not depend",
        f"# on timing.  Checks every {CONTROL_SLEEP_SHORT:g} s at first, then every {CONTROL_SLEEP_LONG:g} s; "
        f"gives up after {CONTROL_TRIES} checks",
        f"# (about {CONTROL_SHORT_TRIES * CONTROL_SLEEP_SHORT + (CONTROL_TRIES - CONTROL_SHORT_TRIES) * CONTROL_SLEEP_LONG:.0f} s"
        " without the harness)."])
    return blocks.deck_text(L)


def resumable(p: Plan, step: int, phase: str, carry: dict | None = None) -> bool:
    """Whether a run resumed from the restart file at `step` (ending a segment of `phase`)
    follows the uninterrupted run's trajectory to the last digit: not from a restart of
    production at a dump frame (every n_dump steps).  Measured on the tiny scene, one rank: a
    run resumed there differs from the uninterrupted one from its first step on, in the last
    digit of the force of one contact of the top wall, with or without the dumps and with or
    without the sorting of the atoms; the cause is not found.  The harness keeps two restart
    files, a segment apart, and frames come every second segment: one of the two is off the
    frames."""
    return phase != "prod" or step % p.n_dump != 0


def resume_gaps(p: Plan, step: int, phase: str) -> tuple[str, ...]:
    """The tables that lose a block when a run resumes from the restart file at `step`:
    chunks.dat from a restart of production between two frames (fix ave/chunk averages over
    the n_dump steps that end at a frame, and a restart file does not hold its partial sums,
    so the resumed run writes its first block at the frame after the next one)."""
    return ("chunks.dat",) if phase == "prod" and step % p.n_dump else ()


def is_current(folder, p: Plan) -> bool:
    """Whether a run folder's deck.in and walls.data are what this code writes for the plan
    (a finished folder is reused by its scene's hash; after a change to the deck, its results
    come from the older deck)."""
    return blocks.holds(folder, {"deck.in": render_deck(p), "walls.data": render_walls_data(p)})


STALE_NOTE = ("made by another version of the deck (its deck.in or walls.data differ from those this code "
              "writes for the scene); its results are reused as they are; delete the folder to run it again")


def write_deck(scene: Scene, out_dir, exact: bool = False, plan_: Plan | None = None) -> Path:
    """Write scene.toml, walls.data and deck.in into the run folder; return the deck's path.
    Each file is written whole or not at all; a folder that cannot be written is a
    FileWriteError (exit code 1); a folder of another scene's run is refused before the plan (the
    walls' Monte Carlo)."""
    return blocks.write_deck(scene, out_dir, exact, plan_, plan, _folder_files)


def _folder_files(p: Plan) -> dict[str, str]:
    data = render_walls_data(p)
    return {"walls.data": data, "deck.in": render_deck(p), WALLS_GEOMETRY: render_wall_geometry(p, data)}


#: The wall arrays' geometry, measured when they are built (walls.data beside it).
WALLS_GEOMETRY = "walls.json"


def render_wall_geometry(p: Plan, walls_data: str) -> str:
    """walls.json: each array's bumpiness by every convention, its nearest-neighbour distance and
    hole radii (:func:`dem.bb.walls.realised_psis`), with the SHA-256 of the walls.data it describes."""
    return json.dumps({"walls_data_sha256": hashlib.sha256(walls_data.encode()).hexdigest(),
                       "bottom": walls.realised_psis(p.bottom), "top": walls.realised_psis(p.top)}, indent=2) + "\n"


def wall_geometry(folder, p: Plan) -> dict:
    """{"bottom": ..., "top": ...} as :func:`dem.bb.walls.realised_psis` gives them: from the run
    folder's walls.json when it describes its walls.data (no triangulation, no scipy), else
    measured on the plan's arrays."""
    folder = Path(folder)
    try:
        geo = json.loads((folder / WALLS_GEOMETRY).read_text())
        if geo["walls_data_sha256"] == hashlib.sha256((folder / "walls.data").read_bytes()).hexdigest():
            return {"bottom": geo["bottom"], "top": geo["top"]}
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return {"bottom": walls.realised_psis(p.bottom), "top": walls.realised_psis(p.top)}


def with_dem(scene: Scene, **changes) -> Scene:
    """The scene with DEM settings changed (validated)."""
    dem = dataclasses.replace(_dem(scene), **changes).validate()
    return dataclasses.replace(scene, dem=dem)
