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

from theory.errors import ParameterError
from theory.scene import Scene, SSDemSettings

from . import contact
from .deck import _banner, _g, handshake_lines, pair_coeff_lines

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


@dataclass(frozen=True)
class SSPlan:
    scene: Scene
    dem: SSDemSettings
    n: int
    L_ins: float
    L_prep: float
    nu_prep: float
    kn: float
    kt: float
    t_c: float
    dt: float
    gamma_dot: float
    n_row: int
    n_seg: int
    n_dump: int
    n_prep: int

    @property
    def frictional(self) -> bool:
        return bool(self.scene.mu)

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
    kn = dem.stiffness
    t_c = contact.collision_time(kn, scene.e)
    dt = t_c / dem.timestep
    gd = scene.I  # gamma_dot = I d^-1 (p/rho)^(1/2) with d = rho = p = 1
    n_row = _steps(min(T_ROW, S_ROW / gd), dt, CHUNK_EVERY)
    n_seg = _steps(max(T_SEGMENT, S_SEGMENT / gd), dt, n_row)
    n_dump = _steps(S_DUMP / gd, dt, n_row)
    return SSPlan(scene=scene, dem=dem, n=n, L_ins=(vol / INSERT_FRACTION) ** (1 / 3),
                  L_prep=(vol / nu_prep) ** (1 / 3), nu_prep=nu_prep, kn=kn, kt=contact.KT_OVER_KN * kn,
                  t_c=t_c, dt=dt, gamma_dot=gd, n_row=n_row, n_seg=n_seg, n_dump=n_dump,
                  n_prep=_steps(T_PREP, dt, n_seg))


def render_deck(p: SSPlan) -> str:
    """The deck text.  Every value a user may change is an ``index`` variable at the top."""
    s, d = p.scene, p.dem
    L: list[str] = []
    add = L.append
    add("# " + "=" * 76)
    add("# shearband: homogeneous simple shear of identical spheres in a periodic box")
    add("# (Lees-Edwards boundaries) at fixed pressure and inertial number")
    add(f"# scene {s.name or s.case} ({s.short_hash}): case SS, I = {s.I!r}, e = {s.e!r}, mu = {s.mu!r}, "
        f"{p.n} spheres")
    add("#")
    add("# Units: d = rho = p = 1 (units lj): sphere mass pi/6, velocities in (p/rho)^(1/2),")
    add("# times in d (rho/p)^(1/2).  Shear: u_x = gamma_dot (y - ylo), gradient in y.")
    add("# Control: d ln ly/dt = gain gamma_dot clip((P_yy - p)/p, -1, 1) holds <P_yy> = p;")
    add("# d xy/dt = gamma_dot ly holds gamma_dot = I (p/rho)^(1/2)/d while ly moves.")
    add("# Run by hand in this folder:   mpirun -np 2 lmp -in deck.in")
    add("# Phases: preparation (insertion, compaction at rest), shear, production; by hand")
    add("# shear and production last fixed strains, under `shearband dem run` the harness")
    add("# ends shear at steady state and production at the target standard error of s/p.")
    add("# " + "=" * 76)

    L += _banner("parameters (index variables: override with  -var NAME VALUE)")
    v = [("I", _g(s.I), "inertial number gamma_dot d (rho/p)^(1/2)"),
         ("p", "1.0", "imposed normal stress P_yy"),
         ("e", _g(s.e), "normal coefficient of restitution")]
    if p.frictional:
        v.append(("mu", _g(s.mu), "contact (sliding) friction"))
    v.append(("kn", _g(p.kn), "normal stiffness k/(p d)"))
    if p.frictional:
        v.append(("kt_over_kn", _g(contact.KT_OVER_KN), "tangential over normal stiffness"))
    v += [
        ("dt_per_tc", _g(d.timestep), "time steps per binary collision time"),
        ("n_spheres", str(p.n), "spheres in the box"),
        ("seed", str(s.seed), "random seed of the insertion"),
        ("nu_insert", _g(INSERT_FRACTION), "volume fraction of the random insertion"),
        ("nu_prep", _g(p.nu_prep), "volume fraction of the compaction at rest"),
        ("gain", _g(GAIN), "rate of the height controller, per unit strain"),
        ("s_shear", _g(S_SHEAR_HAND), "shear strain before production (the harness ends it at steady state)"),
        ("t_prod", _g(p.max_time), "production time limit (max_strain/gamma_dot)"),
        ("control", "0", "1: after each segment wait for the harness's control.in (steady, stop)"),
        ("resume", "0", "1: continue from the restart file resume_file"),
        ("resume_file", "none", "restart file to continue from"),
        ("resume_phase", "prep", "phase of the restart file: prep, shear or prod"),
        ("t_prod_start", "-1", "time production started (when resuming production)"),
    ]
    w = max(len(n) for n, _, _ in v)
    wv = max(len(val) for _, val, _ in v)
    for name, val, note in v:
        add(f"variable {name:<{w}} index {val:<{wv}}  # {note}")
    add("")
    add("# derived values: binary collision time t_c of two spheres (m_eff = pi/12) with the damping")
    add(f"# of coeff_restitution, zeta = -ln e / sqrt(ln^2 e + pi^2)  (here t_c = {p.t_c!r})")
    add("variable m_eff       equal PI/12")
    add("variable zeta        equal -ln(v_e)/sqrt(ln(v_e)^2+PI^2)")
    add("variable t_c         equal PI/(sqrt(v_kn/v_m_eff)*sqrt(1-v_zeta^2))")
    add(f"variable dt          equal v_t_c/v_dt_per_tc                 # here {p.dt!r}")
    if p.frictional:
        add("variable kt          equal v_kt_over_kn*v_kn")
    add("variable gd          equal v_I*sqrt(v_p)                     # gamma_dot, with d = rho = 1")
    add("variable L_insert    equal (v_n_spheres*PI/6/v_nu_insert)^(1/3)")
    add("variable L_prep      equal (v_n_spheres*PI/6/v_nu_prep)^(1/3)")
    add(f"# steps per ss.dat row (a multiple of {CHUNK_EVERY}), per segment (restart file, control check), between")
    add(f"# dump frames, of the preparation: rows every min({T_ROW:g}, {S_ROW:g}/gamma_dot), segments every")
    add(f"# max({T_SEGMENT:g}, {S_SEGMENT:g}/gamma_dot), frames every {S_DUMP:g}/gamma_dot, preparation {T_PREP:g} time units")
    add("# (LAMMPS's equal-style variables have no min() or max(): ternary() instead)")
    add(f"variable t_row       equal ternary({_g(T_ROW)}<{_g(S_ROW)}/v_gd,{_g(T_ROW)},{_g(S_ROW)}/v_gd)")
    add(f"variable t_seg       equal ternary({_g(T_SEGMENT)}>{_g(S_SEGMENT)}/v_gd,{_g(T_SEGMENT)},{_g(S_SEGMENT)}/v_gd)")
    add(f"variable n_row       equal {CHUNK_EVERY}*ternary(v_t_row<{CHUNK_EVERY}*v_dt,1,round(v_t_row/v_dt/{CHUNK_EVERY}))"
        f"  # here {p.n_row}")
    add(f"variable n_seg       equal v_n_row*ternary(v_t_seg<v_n_row*v_dt,1,round(v_t_seg/v_dt/v_n_row))  # here {p.n_seg}")
    add(f"variable n_dump      equal v_n_row*ternary({_g(S_DUMP)}/v_gd<v_n_row*v_dt,1,round({_g(S_DUMP)}/v_gd/v_dt/v_n_row))"
        f"  # here {p.n_dump}")
    add(f"variable n_contacts  equal {CONTACT_EVERY}*v_n_dump")
    add(f"variable n_prep      equal v_n_seg*ternary({_g(T_PREP)}<v_n_seg*v_dt,1,round({_g(T_PREP)}/v_dt/v_n_seg))"
        f"  # here {p.n_prep}")
    add("variable steady      equal 0")
    add("variable stop        equal 0")
    add("variable control_step equal -1                    # the step control.in was written for")
    add("variable control_return string none")

    L += _banner("system: a periodic triclinic box, spheres inserted at random")
    add("units           lj")
    add("atom_style      sphere")
    add("atom_modify     map array")
    add("dimension       3")
    add("boundary        p p p")
    add("comm_modify     vel yes                # ghost velocities carry the Lees-Edwards shift")
    add("newton          off")
    add('if "${resume} == 1" then "jump SELF resume_system"')
    add("region          box prism 0 ${L_insert} 0 ${L_insert} 0 ${L_insert} 0 0 0 units box")
    add("create_box      1 box")
    add("create_atoms    1 random ${n_spheres} ${seed} NULL overlap 1.0 maxtry 1000 units box")
    add("set             type 1 diameter 1.0")
    add("set             type 1 density 1.0")
    add("velocity        all create 0.01 ${seed} dist gaussian units box")
    add("jump            SELF system_ready")
    add("label           resume_system")
    add("read_restart    ${resume_file}")
    add("label           system_ready")

    L += _banner("contacts: linear spring-dashpot, damping that realises e exactly")
    add("pair_style      granular")
    if not p.frictional:
        add("# frictionless: LAMMPS needs a tangential keyword; this one gives zero force")
    L += pair_coeff_lines("* *", "mu" if p.frictional else None)
    add("neighbor        0.2 bin")
    add("neigh_modify    delay 0 every 1 check yes")
    add("timestep        ${dt}")
    add("fix             integrate all nve/sphere")
    add("variable        t equal time")
    add("variable        nu equal count(all)*PI/6/vol")
    add("compute         ke all ke")
    add("compute         dist all pair/local dist cutoff radius")
    add("compute         min_dist all reduce min c_dist inputs local")
    add("variable        overlap equal 1.0-c_min_dist")
    add("variable        wmode string file")
    add('if "${resume} == 1" then "variable wmode string append"')
    add("thermo          ${n_seg}")
    add("thermo_modify   norm no flush yes")
    add('if "${resume} == 1 && ${resume_phase} != prep" then "jump SELF shear_setup"')
    add('if "${resume} == 1" then "jump SELF shear_start"')

    L += _banner("phase 1, preparation: isotropic compaction at rest to nu_prep")
    add("label           prep")
    add('print           "SHEARBAND phase prep step $(step) time $(time)" append phases.txt screen yes')
    add("restart         ${n_prep} restart/step.*.restart   # one restart file, at the end of preparation")
    add("fix             compaction all deform 1 x final 0 ${L_prep} y final 0 ${L_prep} z final 0 ${L_prep} remap x")
    add("thermo_style    custom step time v_nu c_ke v_overlap cpu")
    add("thermo_modify   norm no flush yes")
    add("run             ${n_prep}")
    add("unfix           compaction")
    add('print           "SHEARBAND restart $(step) prep" append restart/index.txt screen yes')

    L += _banner("phase 2, shear: Lees-Edwards boundaries, height under pressure control")
    add("label           shear_start")
    add("# the streaming profile of fix deform, u_x = gamma_dot (y - ylo), added to the velocities")
    add("velocity        all ramp vx 0.0 $(v_gd*ly) y $(ylo) $(yhi) sum yes units box")
    add("label           shear_setup")
    add("# restart files at the end of every segment, on a step on which LAMMPS rebuilds the neighbor")
    add("# lists, so that the contact history goes into the file intact (see the BB deck)")
    add("restart         ${n_seg} restart/step.*.restart")
    add("compute         tdef all temp/deform")
    add("compute         press all pressure tdef")
    add("# P_yy every step for the controller (a fix ave/time, so that the virial is tallied each step)")
    add("fix             pyy all ave/time 1 1 1 c_press[2]")
    add("variable        perr equal (f_pyy-v_p)/v_p")
    add("variable        ly_rate equal v_gain*v_gd*ly*ternary(v_perr>1,1,ternary(v_perr<-1,-1,v_perr))")
    add("variable        xy_rate equal v_gd*ly")
    add("# fix deform's variable style sets ly = ly(run start) + v_ly_change: the change is the")
    add("# current one plus one step at the current rate (likewise xy); refreshed before every run")
    add("variable        ly_run0 equal $(ly:%.17g)")
    add("variable        xy_run0 equal $(xy:%.17g)")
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
    add("thermo_style    custom step time v_nu f_pyy c_press[4] v_T v_overlap cpu")
    add("thermo_modify   norm no flush yes")
    add("variable        s_shear_end equal $(time)+${s_shear}/v_gd")
    add('if "${resume} == 1 && ${resume_phase} == prod" then "jump SELF prod"')
    add("label           shear")
    add('print           "SHEARBAND phase shear step $(step) time $(time)" append phases.txt screen yes')
    add("label           shear_loop")
    add("variable        ly_run0 equal $(ly:%.17g)")
    add("variable        xy_run0 equal $(xy:%.17g)")
    add("run             ${n_seg}")
    add('print           "SHEARBAND restart $(step) shear" append restart/index.txt screen yes')
    add('if "${control} == 1" then "variable control_return string shear_next" "jump SELF control_wait"')
    add("label           shear_next")
    add('if "${steady} == 0 && $(time) < ${s_shear_end}" then "jump SELF shear_loop"')

    L += _banner("phase 3, production: dumps of spheres and contacts, pressure at the dump steps")
    add("label           prod")
    add('if "${t_prod_start} < 0" then "variable t_prod_begin equal $(time)" &')
    add('                else "variable t_prod_begin equal ${t_prod_start}"')
    add("variable        t_prod_end equal ${t_prod_begin}+${t_prod}")
    add('print           "SHEARBAND phase prod step $(step) time $(time)" append phases.txt screen yes')
    add("variable        append string no")
    add('if "${resume} == 1" then "variable append string yes"')
    add("dump            production all custom ${n_dump} production.dump id type radius mass x y z vx vy vz")
    add("dump_modify     production sort id format float %20.15g append ${append}")
    add("# contacts: force on atom id1 from atom id2 = (fn_x, fn_y, fn_z) + (ft_x, ft_y, ft_z);")
    add("# branch (bx, by, bz) = x(id1) - x(id2), minimum image")
    add("compute         contact_ids all property/local patom1 patom2 cutoff radius")
    add("compute         contact_f all pair/local fx fy fz p1 p2 p3 p10 p11 p12 cutoff radius")
    add("dump            contacts all local ${n_contacts} contacts.dump c_contact_ids[1] c_contact_ids[2] &")
    add("                c_contact_f[1] c_contact_f[2] c_contact_f[3] c_contact_f[4] c_contact_f[5] &")
    add("                c_contact_f[6] c_contact_f[7] c_contact_f[8] c_contact_f[9]")
    names = ["id1", "id2", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z", "bx", "by", "bz"]
    cols = " ".join(f"colname {k} {n}" for k, n in enumerate(names, 1))
    add(f"dump_modify     contacts {cols} &")
    add("                format float %20.15g append ${append}")
    add("# LAMMPS's pressure tensor and T on the steps of the contact dump (the harness's check)")
    add("fix             press_out all ave/time ${n_contacts} 1 ${n_contacts} c_press[1] c_press[2] c_press[3] &")
    add("                c_press[4] c_press[5] c_press[6] v_T v_ly_rate v_drift_x ${wmode} press.dat format \" %20.15g\" &")
    add('                title2 "# step Pxx Pyy Pzz Pxy Pxz Pyz T ly_rate drift_x"')
    add("label           prod_loop")
    add("variable        ly_run0 equal $(ly:%.17g)")
    add("variable        xy_run0 equal $(xy:%.17g)")
    add("run             ${n_seg}")
    add('print           "SHEARBAND restart $(step) prod" append restart/index.txt screen yes')
    add('if "${control} == 1" then "variable control_return string prod_next" "jump SELF control_wait"')
    add("label           prod_next")
    add('if "${stop} == 0 && $(time) < ${t_prod_end}" then "jump SELF prod_loop"')
    add('print           "SHEARBAND done step $(step) time $(time)" append phases.txt screen yes')
    add("jump            SELF end_of_deck")

    L += _banner("handshake with the harness (control = 1 only; reached by jump from the loops)")
    add("# as in the BB deck: wait until control.in carries this segment's step")
    L += handshake_lines()
    return "\n".join(L) + "\n"


def run_folder_name(scene: Scene) -> str:
    return f"{scene.name or scene.case}-{scene.short_hash}"


def resolve_folder(scene: Scene, out_dir, exact: bool = False) -> Path:
    out = Path(out_dir)
    if exact or out.name == run_folder_name(scene):
        return out
    return out / run_folder_name(scene)


def write_deck(scene: Scene, out_dir, exact: bool = False, plan_: SSPlan | None = None) -> Path:
    """Write scene.toml and deck.in into the run folder; return the deck's path."""
    p = plan_ if plan_ is not None and plan_.scene == scene else plan(scene)
    folder = resolve_folder(scene, out_dir, exact)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "restart").mkdir(exist_ok=True)
    (folder / "scene.toml").write_text(scene.to_toml())
    deck = folder / "deck.in"
    deck.write_text(render_deck(p))
    return deck


def is_current(folder, p: SSPlan) -> bool:
    try:
        return (Path(folder) / "deck.in").read_text() == render_deck(p)
    except OSError:
        return False

