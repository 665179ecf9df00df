"""The LAMMPS deck of an SS scene: homogeneous simple shear in a periodic box at fixed pressure.

A fully periodic triclinic box (Lees-Edwards boundaries: ``fix deform ... remap v``), no walls,
no gravity; the material and contact model of the BB decks (:mod:`dem.contact`: linear
spring-dashpot with the damping that gives e exactly, ``linear_history`` friction for mu > 0
and no tangential force for mu = 0, k/(p d), dt = t_c/N).

Control.  The normal stress in the gradient direction, P_yy, is held at p = 1 on average and
the shear rate at gamma_dot = I d^-1 (p/rho)^(1/2), whatever the height: both through
``fix deform``'s variable style (``fix press/berendsen`` refuses triclinic boxes).  Each step

    d ln L_y / dt = GAIN gamma_dot clip((P_yy - p)/p, -1, 1),     d xy / dt = gamma_dot L_y,

with P_yy from ``compute pressure`` (kinetic part about the streaming profile, from
``compute temp/deform``).  The first is an integral controller on ln L_y: over a long run
ln L_y stays bounded, so the time average of P_yy is p exactly, whatever the noise; its rate is
a fraction GAIN of the shear rate, so the box relaxes over 1/GAIN strains far from p and a
contact network is never squeezed faster than the shear rearranges it (the elastic response
of the contacts is about 10^3 times stiffer than the flow's; a rate set in absolute time would
either ring at low I or be too slow at high I).  The second keeps I fixed while L_y moves.

:func:`plan` gives the numbers, :func:`render_deck` the deck (a block of ``index`` variables,
then the commands), :func:`write_deck` the run folder (``scene.toml``, ``deck.in``).  By hand:
``mpirun -np 2 lmp -in deck.in``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dem import contact
from dem import deckblocks as blocks
from dem.deckblocks import banner, number, resolve_folder, run_folder_name  # noqa: F401  (dem.ss.deck's names for the run folder)
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

#: Volume fraction of the random insertion, and of the compaction at rest that follows it
#: (frictional spheres, frictionless ones): below every steady state of the set but close to
#: the dense ones, so that the controller has little to do.
INSERT_FRACTION = 0.2
PREP_FRACTION = {True: 0.55, False: 0.58}
T_PREP = 10.0              # compaction at rest, d (rho/p)^(1/2)
GAIN = 0.1                 # the controller's rate, per unit strain (module docstring)
#: Output intervals: a row of ss.dat (averages of samples every CHUNK_EVERY steps) every
#: min(T_ROW, S_ROW/gamma_dot); a segment (restart file, control check) every
#: max(T_SEGMENT, S_SEGMENT/gamma_dot); a dump frame every S_DUMP/gamma_dot, contacts every
#: CONTACT_EVERY frames.
CHUNK_EVERY = 10
T_ROW, S_ROW = 0.05, 0.005
T_SEGMENT, S_SEGMENT = 1.0, 0.1
S_DUMP = 0.1
CONTACT_EVERY = 5
#: The shear phase before production when the deck runs by hand, in strain.
S_SHEAR_HAND = 3.0
SS_COLUMNS = ["step", "time", "Pxx", "Pyy", "Pzz", "Pxy", "Pxz", "Pyz", "T", "drift_x"]
DIAG_COLUMNS = ["step", "time", "ly", "nu", "ke", "max_overlap", "xy"]
PRESS_COLUMNS = ["step", "Pxx", "Pyy", "Pzz", "Pxy", "Pxz", "Pyz", "T", "ly_rate", "drift_x"]
#: What the restart index carries beside each restart file of shear and production (the state
#: the file does not hold): the controller's P_yy, to 17 digits (exactly); whether fix deform's
#: box flip is pending (:func:`resumable`), 1 or 0, by fix deform's own test of the tilt.
CARRY = (("pyy_restart", "$(f_pyy:%.17g)"), ("flip_pending", "$(abs(xy*(1.0/lx))>0.5:%.0f)"))
#: The atoms' own positions at every segment's end, for a resumed run (see the deck's comment).
KEEP_X = "fix             keep_x all store/state ${n_seg} x y z"
#: Before every run of the shear and production: fix deform's reference ly and xy made again.
RUN_START = ["variable        ly_run0 equal $(ly:%.17g)",
             "variable        xy_run0 equal $(xy:%.17g)"]


@dataclass(frozen=True)
class SSPlan(blocks.DeckPlan):
    n: int
    L_ins: float
    L_prep: float
    nu_prep: float
    gamma_dot: float
    n_row: int
    n_seg: int
    n_dump: int
    n_prep: int

    @property
    def t_prep(self) -> float:
        return self.n_prep * self.dt

    @property
    def max_time(self) -> float:
        """Production limit in time units: max_strain/gamma_dot, or max_time if shorter."""
        t = self.dem.max_strain / self.gamma_dot
        return min(t, self.dem.max_time) if self.dem.max_time is not None else t


def _steps(t: float, dt: float, unit: int) -> int:
    """Steps in time t, a positive multiple of unit."""
    return unit * max(1, round(t / dt / unit))


def plan(scene: Scene) -> SSPlan:
    if scene.case != "SS":
        raise ParameterError("case", scene.case, "this deck is for case SS (homogeneous simple shear)")
    dem = scene.dem.validate()
    n = dem.n_spheres
    vol = n * contact.SPHERE_MASS  # volume of the spheres (rho = 1)
    nu_prep = PREP_FRACTION[bool(scene.mu)]
    numbers = blocks.contact_numbers(scene, dem)
    dt = numbers["dt"]
    gd = scene.I  # gamma_dot = I d^-1 (p/rho)^(1/2) with d = rho = p = 1
    n_row = _steps(min(T_ROW, S_ROW / gd), dt, CHUNK_EVERY)
    n_seg = _steps(max(T_SEGMENT, S_SEGMENT / gd), dt, n_row)
    n_dump = _steps(S_DUMP / gd, dt, n_row)
    return SSPlan(scene=scene, dem=dem, **numbers, n=n, L_ins=(vol / INSERT_FRACTION) ** (1 / 3),
                  L_prep=(vol / nu_prep) ** (1 / 3), nu_prep=nu_prep, gamma_dot=gd, n_row=n_row, n_seg=n_seg,
                  n_dump=n_dump, n_prep=_steps(T_PREP, dt, n_seg))


def render_deck(p: SSPlan) -> str:
    """The deck text: the opening (every value a user may change an ``index`` variable), the
    periodic box, the compaction at rest, the controlled shear, production."""
    s = p.scene
    L = blocks.opening_lines(
        p,
        about=["shearband: homogeneous simple shear of identical spheres in a periodic box",
               "(Lees-Edwards boundaries) at fixed pressure and inertial number",
               f"scene {s.name or s.case} ({s.short_hash}): case SS, I = {s.I!r}, e = {s.e!r}, mu = {s.mu!r}, "
               f"{p.n} spheres"],
        units=["Shear: u_x = gamma_dot (y - ylo), gradient in y.",
               "Control: d ln ly/dt = gain gamma_dot clip((P_yy - p)/p, -1, 1) holds <P_yy> = p;",
               "d xy/dt = gamma_dot ly holds gamma_dot = I (p/rho)^(1/2)/d while ly moves."],
        phases=["Phases: preparation (insertion, compaction at rest), shear, production; by hand",
                "shear and production last fixed strains, under `shearband dem run` the harness",
                "ends shear at steady state and production at the target standard error of s/p."],
        drive=("I", number(s.I), "inertial number gamma_dot d (rho/p)^(1/2)"),
        load="imposed normal stress P_yy",
        spheres=("n_spheres", str(p.n), "spheres in the box"),
        own=[("nu_insert", number(INSERT_FRACTION), "volume fraction of the random insertion"),
             ("nu_prep", number(p.nu_prep), "volume fraction of the compaction at rest"),
             ("gain", number(GAIN), "rate of the height controller, per unit strain"),
             ("s_shear", number(S_SHEAR_HAND), "shear strain before production (the harness ends it at steady state)"),
             ("t_prod", number(p.max_time), "production time limit (max_strain/gamma_dot)"),
             ("pyy_restart", "-1", "the controller's P_yy at the restart's step (when resuming shear or production)")],
        resume_phase="phase of the restart file: prep, shear or prod",
        collision_notes=[
            "# derived values: binary collision time t_c of two spheres (m_eff = pi/12) with the damping",
            f"# of coeff_restitution, zeta = -ln e / sqrt(ln^2 e + pi^2)  (here t_c = {p.t_c!r})"],
        derived=[
            "variable gd          equal v_I*sqrt(v_p)                     # gamma_dot, with d = rho = 1",
            "variable L_insert    equal (v_n_spheres*PI/6/v_nu_insert)^(1/3)",
            "variable L_prep      equal (v_n_spheres*PI/6/v_nu_prep)^(1/3)",
            f"# steps per ss.dat row (a multiple of {CHUNK_EVERY}), per segment (restart file, control check), between",
            f"# dump frames, of the preparation: rows every min({T_ROW:g}, {S_ROW:g}/gamma_dot), segments every",
            f"# max({T_SEGMENT:g}, {S_SEGMENT:g}/gamma_dot), frames every {S_DUMP:g}/gamma_dot, "
            f"preparation {T_PREP:g} time units",
            "# (LAMMPS's equal-style variables have no min() or max(): ternary() instead)",
            f"variable t_row       equal ternary({number(T_ROW)}<{number(S_ROW)}/v_gd,{number(T_ROW)},{number(S_ROW)}/v_gd)",
            f"variable t_seg       equal ternary({number(T_SEGMENT)}>{number(S_SEGMENT)}/v_gd,{number(T_SEGMENT)},"
            f"{number(S_SEGMENT)}/v_gd)",
            f"variable n_row       equal {CHUNK_EVERY}*ternary(v_t_row<{CHUNK_EVERY}*v_dt,1,"
            f"round(v_t_row/v_dt/{CHUNK_EVERY}))  # here {p.n_row}",
            f"variable n_seg       equal v_n_row*ternary(v_t_seg<v_n_row*v_dt,1,round(v_t_seg/v_dt/v_n_row))"
            f"  # here {p.n_seg}",
            f"variable n_dump      equal v_n_row*ternary({number(S_DUMP)}/v_gd<v_n_row*v_dt,1,"
            f"round({number(S_DUMP)}/v_gd/v_dt/v_n_row))  # here {p.n_dump}",
            f"variable n_contacts  equal {CONTACT_EVERY}*v_n_dump",
            f"variable n_prep      equal v_n_seg*ternary({number(T_PREP)}<v_n_seg*v_dt,1,"
            f"round({number(T_PREP)}/v_dt/v_n_seg))  # here {p.n_prep}"])
    add = L.append

    L += banner("system: a periodic triclinic box, spheres inserted at random")
    L += blocks.system_lines(
        "p p p", "vel yes                # ghost velocities carry the Lees-Edwards shift", [],
        ["region          box prism 0 ${L_insert} 0 ${L_insert} 0 ${L_insert} 0 0 0 units box",
         "create_box      1 box",
         "create_atoms    1 random ${n_spheres} ${seed} NULL overlap 1.0 maxtry 1000 units box"],
        "velocity        all create 0.01 ${seed} dist gaussian units box")
    add("# the positions in a restart file are not the atoms' own: under fix deform LAMMPS maps them into")
    add("# the box in the file (through lamda coordinates, which moves some in their last bit), and every")
    add("# run maps them at its set-up, so a run resumed from the file would map twice what the run that")
    add("# wrote it mapped once.  fix keep_x holds the atoms' own at every segment's end (after fix")
    add("# deform's remap of preparation) and goes into the file exactly: a resumed run puts them back")
    add(f'if "${{resume}} == 1" then "{KEEP_X}" "variable x_kept atom f_keep_x[1]" &')
    add('                "variable y_kept atom f_keep_x[2]" "variable z_kept atom f_keep_x[3]" &')
    add('                "set group all x v_x_kept y v_y_kept z v_z_kept"')

    L += blocks.contact_lines(p)
    add("fix             integrate all nve/sphere")
    add("variable        t equal time")
    add("variable        nu equal count(all)*PI/6/vol")
    add("compute         ke all ke")
    L += blocks.overlap_lines()
    add("thermo          ${n_seg}")
    add(blocks.THERMO_MODIFY)
    add('if "${resume} == 1 && ${resume_phase} != prep" then "jump SELF shear_setup"')
    add('if "${resume} == 1" then "jump SELF shear_start"')

    L += banner("phase 1, preparation: isotropic compaction at rest to nu_prep")
    add("label           prep")
    add(blocks.phase_mark("prep"))
    add("restart         ${n_prep} restart/step.*.restart   # one restart file, at the end of preparation")
    add("fix             compaction all deform 1 x final 0 ${L_prep} y final 0 ${L_prep} z final 0 ${L_prep} remap x")
    add(KEEP_X)
    L += blocks.thermo_style_lines("step time v_nu c_ke v_overlap cpu")
    add("run             ${n_prep}")
    add("unfix           compaction")
    add(blocks.restart_mark("prep"))

    L += banner("phase 2, shear: Lees-Edwards boundaries, height under pressure control")
    add("label           shear_start")
    add("# the streaming profile of fix deform, u_x = gamma_dot (y - ylo), added to the velocities")
    add("velocity        all ramp vx 0.0 $(v_gd*ly) y $(ylo) $(yhi) sum yes units box")
    add("label           shear_setup")
    add("# restart files at the end of every segment, on a step on which LAMMPS rebuilds the neighbor")
    add("# lists, so that the contact history goes into the file intact (see the BB deck)")
    add(blocks.SEGMENT_RESTART)
    add("compute         tdef all temp/deform")
    add("compute         press all pressure tdef")
    add("# P_yy every step for the controller (a fix ave/time, so that the virial is tallied each step)")
    add("fix             pyy all ave/time 1 1 1 c_press[2]")
    add("# a restart file does not hold fix pyy's value: the restart index carries it, and a run")
    add("# resumed in shear or production controls with it on its restart's step (the set-up), as")
    add("# the run that wrote the file did, and with fix pyy's own from the next step on")
    add("variable        pyy_ctrl equal f_pyy")
    add('if "${resume} == 1 && ${resume_phase} != prep" then &')
    add('                "variable pyy_ctrl equal ternary(step>$(step),f_pyy,${pyy_restart})"')
    add("variable        perr equal (v_pyy_ctrl-v_p)/v_p")
    add("variable        ly_rate equal v_gain*v_gd*ly*ternary(v_perr>1,1,ternary(v_perr<-1,-1,v_perr))")
    add("variable        xy_rate equal v_gd*ly")
    add("# fix deform's variable style sets ly = ly(run start) + v_ly_change: the change is the")
    add("# current one plus one step at the current rate (likewise xy); refreshed before every run")
    L += RUN_START
    add("variable        ly_change equal ly-v_ly_run0+dt*v_ly_rate")
    add("variable        xy_change equal xy-v_xy_run0+dt*v_xy_rate")
    add("fix             shear all deform 1 xy variable v_xy_change v_xy_rate y variable v_ly_change v_ly_rate &")
    add("                remap v flip yes")
    add("# T: one third of the mean square velocity about the local mean, the streaming profile plus")
    add("# the uniform drift that Lees-Edwards crossings give the whole box (its x momentum is not")
    add("# conserved); temp/deform removes the profile only and gives m <v'^2> 3N/(3N - 3), m = pi/6.")
    add("# The drift <v'> = <v> - gamma_dot (<y> - ylo) e_x (wrapped positions) is taken off here.")
    add("compute         vmean all reduce ave vx vy vz")
    add("compute         ymean all reduce ave y")
    add("variable        drift_x equal c_vmean[1]-v_gd*(c_ymean-ylo)")
    add("variable        T equal c_tdef*(3*count(all)-3)/(3*count(all))/(PI/6)-(v_drift_x^2+c_vmean[2]^2+c_vmean[3]^2)/3")
    add(f"# sampled every {CHUNK_EVERY} steps, averaged over a row")
    add(f"fix             ss_out all ave/time {CHUNK_EVERY} $(v_n_row/{CHUNK_EVERY}:%.0f) ${{n_row}} v_t "
        "c_press[1] c_press[2] c_press[3] &")
    add("                c_press[4] c_press[5] c_press[6] v_T v_drift_x ${wmode} ss.dat format \" %20.15g\" &")
    add('                title2 "# step time Pxx Pyy Pzz Pxy Pxz Pyz T drift_x"')
    add("variable        box_ly equal ly")
    add("variable        box_xy equal xy")
    add("fix             geom_out all ave/time ${n_row} 1 ${n_row} v_t v_box_ly v_nu c_ke v_overlap v_box_xy &")
    add("                ${wmode} diag.dat format \" %20.15g\" title2 \"# step time ly nu ke max_overlap xy\"")
    L += blocks.thermo_style_lines("step time v_nu f_pyy c_press[4] v_T v_overlap cpu")
    add("variable        s_shear_end equal $(time)+${s_shear}/v_gd")
    add("# a resumed run goes on where the run that wrote its restart file went on after it (the")
    add("# segment loops' *_resume labels); production first sets up its dumps and averages")
    add('if "${resume} == 1 && ${resume_phase} != prep" then "variable s_shear_end equal ${t_shear_start}+${s_shear}/v_gd"')
    add(f'if {blocks.RESUMING_PRODUCTION} then "jump SELF prod_setup"')
    add('if "${resume} == 1 && ${resume_phase} == shear" then "jump SELF shear_resume"')
    add(blocks.phase_mark("shear"))
    L += blocks.segment_loop_lines("shear", "${steady} == 0 && $(time) < ${s_shear_end}", RUN_START, carry=CARRY)

    L += banner("phase 3, production: dumps of spheres and contacts, pressure at the dump steps")
    L += blocks.production_start_lines()
    L += blocks.sphere_dump_lines(spins=False)
    L += blocks.contact_dump_lines("n_contacts")
    add("# LAMMPS's pressure tensor and T on the steps of the contact dump (the harness's check)")
    add("fix             press_out all ave/time ${n_contacts} 1 ${n_contacts} c_press[1] c_press[2] c_press[3] &")
    add("                c_press[4] c_press[5] c_press[6] v_T v_ly_rate v_drift_x ${wmode} press.dat format \" %20.15g\" &")
    add('                title2 "# step Pxx Pyy Pzz Pxy Pxz Pyz T ly_rate drift_x"')
    L += blocks.production_resume_lines(["production", "contacts"])
    L += blocks.segment_loop_lines("prod", "${stop} == 0 && $(time) < ${t_prod_end}", RUN_START, carry=CARRY)
    L += blocks.end_lines(["# as in the BB deck: wait until control.in carries this segment's step"])
    return blocks.deck_text(L)


def plan_in(scene: Scene, folder) -> SSPlan:
    """The plan of a scene for a folder that may already hold its deck: :func:`plan` (the SS deck
    reads nothing back)."""
    return plan(scene)


def resume_gaps(p: SSPlan, step: int, phase: str) -> tuple[str, ...]:
    """The tables that lose a block across a resume from that restart (:meth:`dem.case.Case.resume_gaps`):
    none in the SS deck."""
    return ()


def resumable(p: SSPlan, step: int, phase: str, carry: dict | None = None) -> bool:
    """Whether a run resumed from the restart file at `step` (ending a segment of `phase`, with
    the index's `carry`) follows the uninterrupted run's trajectory to the last digit: not when
    fix deform's box flip is pending there.  Fix deform flips the box on the step after the one
    on which the tilt passed half the box length, and a restart file does not hold a pending
    flip: the run that wrote it flips on the next step, a run resumed from it one step later
    (its fix deform sees the tilt only then).  Flips come once every strain of about one, a
    segment is a tenth of that or the strain of one time unit, and the harness keeps two restart
    files a segment apart: one of them has no flip pending."""
    return (carry or {}).get("flip_pending", "0") != "1"


def write_deck(scene: Scene, out_dir, exact: bool = False, plan_: SSPlan | None = None) -> Path:
    """Write scene.toml and deck.in into the run folder; return the deck's path.  Each file is
    written whole or not at all; a folder that cannot be written is a FileWriteError (exit
    code 1)."""
    return blocks.write_deck(scene, out_dir, exact, plan_, plan, lambda p: {"deck.in": render_deck(p)})


def is_current(folder, p: SSPlan) -> bool:
    return blocks.holds(folder, {"deck.in": render_deck(p)})


STALE_NOTE = ("made by another version of the SS deck (its deck.in differs from the one this code writes for the "
              "scene); its results are reused as they are; delete the folder to run it again")
