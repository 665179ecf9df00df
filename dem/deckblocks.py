"""The blocks both decks are made of: plane shear between walls (:mod:`dem.bb.deck`) and
homogeneous simple shear (:mod:`dem.ss.deck`).

Each block is a function that returns the deck's lines (LAMMPS commands and the comments
beside them); a deck is its blocks in order with the lines of its own geometry between them.
What the two decks share lives here once: the header, the ``index`` variables and the values
derived from them, the system set-up and the resume jump, the contact model, the overlap and
output-mode variables, the segment loop with its restart index and handshake, the start of
production, the dumps of spheres and contacts, and the end of the deck with the handshake's
wait loop.  Also the run folder a deck is written into (its name, its files written whole).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dem import contact
from theory.kit.errors import RunFolderError
from theory.kit.files import atomic_write, make_folder
from theory.kit.scene import DemSettings, Scene, SSDemSettings

#: Handshake: LAMMPS checks control.in every CONTROL_SLEEP_SHORT s for the first
#: CONTROL_SHORT_TRIES checks, then every CONTROL_SLEEP_LONG s, and quits after CONTROL_TRIES.
CONTROL_SLEEP_SHORT = 0.001
CONTROL_SHORT_TRIES = 200
CONTROL_SLEEP_LONG = 0.2
CONTROL_TRIES = 3200
#: Restart files at the end of every segment (the last step of each run).
SEGMENT_RESTART = "restart         ${n_seg} restart/step.*.restart"
THERMO_MODIFY = "thermo_modify   norm no flush yes"
RULE = "# " + "=" * 76


def number(x) -> str:
    """A number as LAMMPS reads it back exactly."""
    return repr(float(x)) if isinstance(x, float) else str(x)


def banner(title: str) -> list[str]:
    return ["", "# " + "-" * 76, f"# {title}", "# " + "-" * 76]


def deck_text(lines: list[str]) -> str:
    return "\n".join(lines) + "\n"


def header_lines(about: list[str], units: list[str], phases: list[str]) -> list[str]:
    """The comment block that opens a deck: what it simulates (`about`), the units with what the
    deck adds to them (`units`, the first line continues the one on time), how to run it by
    hand and its phases."""
    return [RULE, *(f"# {ln}" for ln in about), "#",
            "# Units: d = rho = p = 1 (units lj): sphere mass pi/6, velocities in (p/rho)^(1/2),",
            f"# times in d (rho/p)^(1/2).  {units[0]}", *(f"# {ln}" for ln in units[1:]),
            "# Run by hand in this folder:   mpirun -np 2 lmp -in deck.in",
            *(f"# {ln}" for ln in phases), RULE]


@dataclass(frozen=True)
class DeckPlan:
    """What the plan of every deck holds: the scene, its DEM settings and the numbers of its
    contact model (:func:`contact_numbers`)."""
    scene: Scene
    dem: DemSettings | SSDemSettings
    kn: float
    kt: float
    t_c: float
    dt: float

    @property
    def frictional(self) -> bool:
        """Whether the flow-flow contacts have friction."""
        return bool(self.scene.mu)

    @property
    def mu_wall(self) -> float | None:
        """Friction of flow-wall contacts when the scene sets it apart from mu, else None."""
        return None

    @property
    def rotation(self) -> bool:
        """Whether any contact has friction, so that the spheres' spins matter (and the
        tangential stiffness kt is defined)."""
        return self.frictional


def contact_numbers(scene: Scene, dem: DemSettings | SSDemSettings) -> dict[str, float]:
    """The fields kn, kt, t_c and dt of a :class:`DeckPlan`: the stiffness, the tangential one,
    the binary collision time of two spheres and the time step, dt = t_c / timestep."""
    kn = dem.stiffness
    t_c = contact.collision_time(kn, scene.e)
    return {"kn": kn, "kt": contact.KT_OVER_KN * kn, "t_c": t_c, "dt": t_c / dem.timestep}


def opening_lines(p: DeckPlan, *, about: list[str], units: list[str], phases: list[str],
                  drive: tuple[str, str, str], load: str, spheres: tuple[str, str, str],
                  own: list[tuple[str, str, str]], resume_phase: str, collision_notes: list[str],
                  derived: list[str]) -> list[str]:
    """The opening of a deck, up to its first command: the header (:func:`header_lines`), the
    parameters block, where every value a user may change is an ``index`` variable (the
    deck's drive, the load p, the contact model, the number of spheres and the seed of their
    insertion, the deck's `own` variables, those the harness sets), then the values derived
    from them (the collision time and time step under `collision_notes`, the deck's
    `derived` lines, the variables control.in sets)."""
    v = [drive, ("p", "1.0", load), *contact_variables(p), spheres,
         ("seed", str(p.scene.seed), "random seed of the insertion"), *own, *harness_variables(resume_phase)]
    return [*header_lines(about, units, phases), *variable_lines(v), *collision_notes,
            *collision_time_lines(p), *derived, *control_variable_lines()]


def contact_variables(p: DeckPlan) -> list[tuple[str, str, str]]:
    """The index variables of the contact model (name, value, note): e, mu when the flow-flow
    contacts have friction, mu_wall when the scene sets it, kn, kt_over_kn when any contact has
    friction, dt_per_tc."""
    v = [("e", number(p.scene.e), "normal coefficient of restitution")]
    if p.frictional:
        v.append(("mu", number(p.scene.mu), "contact (sliding) friction"))
    if p.mu_wall is not None:
        v.append(("mu_wall", number(p.mu_wall), "friction of flow-wall contacts"))
    v.append(("kn", number(p.kn), "normal stiffness k/(p d)"))
    if p.rotation:
        v.append(("kt_over_kn", number(contact.KT_OVER_KN), "tangential over normal stiffness"))
    v.append(("dt_per_tc", number(p.dem.timestep), "time steps per binary collision time"))
    return v


def harness_variables(resume_phase_note: str) -> list[tuple[str, str, str]]:
    """The index variables the harness sets: the handshake, the restart file to resume from."""
    return [
        ("control", "0", "1: after each segment wait for the harness's control.in (steady, stop)"),
        ("resume", "0", "1: continue from the restart file resume_file"),
        ("resume_file", "none", "restart file to continue from"),
        ("resume_phase", "prep", resume_phase_note),
        ("t_shear_start", "-1", "time shear started (when resuming shear)"),
        ("t_prod_start", "-1", "time production started (when resuming production)"),
    ]


def variable_lines(v: list[tuple[str, str, str]]) -> list[str]:
    """The parameters block: one aligned ``variable NAME index VALUE  # note`` line a variable."""
    w = max(len(n) for n, _, _ in v)
    wv = max(len(val) for _, val, _ in v)
    return [*banner("parameters (index variables: override with  -var NAME VALUE)"),
            *(f"variable {name:<{w}} index {val:<{wv}}  # {note}" for name, val, note in v), ""]


def collision_time_lines(p: DeckPlan) -> list[str]:
    """The binary collision time of two spheres and the time step from the index variables (the
    same as :func:`contact_numbers`), and kt when a contact has friction."""
    lines = ["variable m_eff       equal PI/12",
             "variable zeta        equal -ln(v_e)/sqrt(ln(v_e)^2+PI^2)",
             "variable t_c         equal PI/(sqrt(v_kn/v_m_eff)*sqrt(1-v_zeta^2))",
             f"variable dt          equal v_t_c/v_dt_per_tc                 # here {p.dt!r}"]
    if p.rotation:
        lines.append("variable kt          equal v_kt_over_kn*v_kn")
    return lines


def control_variable_lines() -> list[str]:
    """The variables control.in sets (steady, stop, the step it was written for) and the label
    the handshake jumps back to."""
    return ["variable steady      equal 0",
            "variable stop        equal 0",
            "variable control_step equal -1                    # the step control.in was written for",
            "variable control_return string none"]


def system_lines(boundary: str, comm_modify: str, layout: list[str], create: list[str],
                 velocity: str) -> list[str]:
    """Units and atom style, then the spheres: made (`create`, then unit diameter and density,
    then `velocity`) on a fresh start, read from the restart file on a resume."""
    return ["units           lj",
            "atom_style      sphere",
            "atom_modify     map array",
            "dimension       3",
            f"boundary        {boundary}",
            f"comm_modify     {comm_modify}",
            "newton          off",
            *layout,
            "shell           mkdir restart                # the folder of the restart files and their index",
            'if "${resume} == 1" then "jump SELF resume_system"',
            *create,
            "set             type 1 diameter 1.0",
            "set             type 1 density 1.0",
            velocity,
            "jump            SELF system_ready",
            "label           resume_system",
            "read_restart    ${resume_file}",
            "label           system_ready"]


def pair_coeff_lines(types: str, mu_var: str | None) -> list[str]:
    """The contact model of every deck: `pair_coeff TYPES` for a linear spring-dashpot with the
    damping that realises e exactly, and linear_history friction with the index variable
    `mu_var` (None: frictionless, the zero-force tangential keyword LAMMPS needs)."""
    head = f"pair_coeff      {types} hooke ${{kn}} ${{e}} damping coeff_restitution &"
    if mu_var is None:
        return [head, "                tangential linear_nohistory 0.0 0.0"]
    return [head, f"                tangential linear_history ${{kt}} {number(contact.X_GAMMA_T)} ${{{mu_var}}}"]


def contact_lines(p: DeckPlan, exclude: str = "") -> list[str]:
    """The contacts block: the pair style, the flow-flow contacts, the flow-wall ones when the
    scene gives them a friction of their own (types 1 with 2 and 3), the neighbour lists (with
    `exclude`, the pairs that never interact) and the time step."""
    lines = [*banner("contacts: linear spring-dashpot, damping that realises e exactly"),
             "pair_style      granular"]
    if not p.frictional:
        lines.append("# frictionless: LAMMPS needs a tangential keyword; this one gives zero force")
    lines += pair_coeff_lines("* *", "mu" if p.frictional else None)
    if p.mu_wall is not None:
        lines.append("# flow-wall contacts (types 1 with 2 and 3): their own friction mu_wall")
        lines += pair_coeff_lines("1 2*3", "mu_wall" if p.mu_wall else None)
    return [*lines, "neighbor        0.2 bin", f"neigh_modify    delay 0 every 1 check yes{exclude}",
            "timestep        ${dt}"]


def overlap_lines(max_distance: bool = False) -> list[str]:
    """v_overlap, the largest overlap of two spheres (one minus the smallest centre distance
    of a contact), and wmode, the file mode of the averaged outputs (appended to on a resume).
    `max_distance`: also the compute of the largest distance, which the BB deck has always
    defined."""
    return ["compute         dist all pair/local dist cutoff radius",
            *(["compute         max_overlap all reduce max c_dist inputs local"] if max_distance else []),
            "compute         min_dist all reduce min c_dist inputs local",
            "variable        overlap equal 1.0-c_min_dist",
            "variable        wmode string file",
            'if "${resume} == 1" then "variable wmode string append"']


def thermo_style_lines(columns: str) -> list[str]:
    return [f"thermo_style    custom {columns}", THERMO_MODIFY]


def phase_mark(phase: str) -> str:
    """The line of phases.txt that marks the start of a phase."""
    return f'print           "SHEARBAND phase {phase} step $(step) time $(time)" append phases.txt screen yes'


def restart_mark(phase: str, carry: tuple[tuple[str, str], ...] = ()) -> str:
    """The line of restart/index.txt for the restart file of the segment just run: its step and
    phase, and ``NAME=VALUE`` for each (index variable, value) of `carry`, the state that the
    restart file does not hold and a run resumed from it is given back (``-var NAME VALUE``)."""
    extra = "".join(f" {name}={value}" for name, value in carry)
    return f'print           "SHEARBAND restart $(step) {phase}{extra}" append restart/index.txt screen yes'


def segment_loop_lines(phase: str, again: str, before_run: list[str] = (), handshake: bool = True,
                       carry: tuple[tuple[str, str], ...] = ()) -> list[str]:
    """A phase's loop of segments: `before_run`, a run of n_seg steps (its restart file
    indexed, with the state it does not hold: `carry`, see :func:`restart_mark`), the
    harness's handshake (with `handshake`), and another segment while the LAMMPS condition
    `again` holds.  A run resumed from a restart file of the phase enters at the label
    ``{phase}_resume``, right after that file was indexed: it goes on exactly as the run that
    wrote it went on (the handshake for that step, then the condition)."""
    lines = [f"label           {phase}_loop", *before_run, "run             ${n_seg}", restart_mark(phase, carry),
             f"label           {phase}_resume"]
    if handshake:
        lines += [f'if "${{control}} == 1" then "variable control_return string {phase}_next" "jump SELF control_wait"',
                  f"label           {phase}_next"]
    return [*lines, f'if "{again}" then "jump SELF {phase}_loop"']


#: The condition under which a run resumes production (from a restart file of production).
RESUMING_PRODUCTION = '"${resume} == 1 && ${resume_phase} == prod"'


def production_start_lines() -> list[str]:
    """The start of production: its mark, then (where a run resumed in production enters, label
    ``prod_setup``) its end time (from its start, kept on a resume) and whether the dumps are
    appended to (on a resume)."""
    return ["label           prod",
            phase_mark("prod"),
            "label           prod_setup",
            'if "${t_prod_start} < 0" then "variable t_prod_begin equal $(time)" &',
            '                else "variable t_prod_begin equal ${t_prod_start}"',
            "variable        t_prod_end equal ${t_prod_begin}+${t_prod}",
            "variable        append string no",
            'if "${resume} == 1" then "variable append string yes"']


def production_resume_lines(dumps: list[str]) -> list[str]:
    """The end of production's set-up on a run resumed in production: no frame of the `dumps`
    at the restart's step (the run that wrote the restart file wrote it at the end of that step;
    written again at the set-up of the resumed run it would differ: the top wall's velocities
    made again by fix rigid, the contact forces with the ghost atoms' velocities of the set-up),
    then on into the segment loop where the restart file was indexed."""
    delays = " ".join(f'"dump_modify {d} delay $(step+1)"' for d in dumps)
    return ["# a resumed production goes on after its restart file was indexed (phase 3's segment loop);",
            "# the dumps at that step are written already",
            f'if {RESUMING_PRODUCTION} then {delays} "jump SELF prod_resume"']


def sphere_dump_lines(spins: bool) -> list[str]:
    """The dump of every sphere every n_dump steps at full precision; with `spins`, the angular
    velocities too."""
    head = "dump            production all custom ${n_dump} production.dump id type radius mass x y z vx vy vz"
    if spins:
        lines = ["# angular velocities: the dissipation of frictional contacts needs the relative",
                 "# velocity at the contact point, spin included",
                 head + " &", "                omegax omegay omegaz"]
    else:
        lines = [head]
    return [*lines, 'dump_modify     production sort id format float %20.15g append ${append}']


CONTACT_COLUMNS = ["id1", "id2", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z", "bx", "by", "bz"]


def contact_dump_lines(every: str) -> list[str]:
    """The dump of every contact (ids, normal and tangential force, branch vector) every
    `every` steps (a variable's name)."""
    cols = " ".join(f"colname {k} {n}" for k, n in enumerate(CONTACT_COLUMNS, 1))
    return ["# contacts: force on atom id1 from atom id2 = (fn_x, fn_y, fn_z) + (ft_x, ft_y, ft_z);",
            "# branch (bx, by, bz) = x(id1) - x(id2), minimum image",
            "compute         contact_ids all property/local patom1 patom2 cutoff radius",
            "compute         contact_f all pair/local fx fy fz p1 p2 p3 p10 p11 p12 cutoff radius",
            f"dump            contacts all local ${{{every}}} contacts.dump c_contact_ids[1] c_contact_ids[2] &",
            "                c_contact_f[1] c_contact_f[2] c_contact_f[3] c_contact_f[4] c_contact_f[5] &",
            "                c_contact_f[6] c_contact_f[7] c_contact_f[8] c_contact_f[9]",
            f"dump_modify     contacts {cols} &",
            "                format float %20.15g append ${append}"]


def end_lines(handshake_notes: list[str]) -> list[str]:
    """The end of the deck: the done mark, then the handshake (reached only by jump from the
    loops) under its notes."""
    return ['print           "SHEARBAND done step $(step) time $(time)" append phases.txt screen yes',
            "jump            SELF end_of_deck",
            *banner("handshake with the harness (control = 1 only; reached by jump from the loops)"),
            *handshake_notes, *handshake_lines()]


def handshake_lines() -> list[str]:
    """The wait loop at a segment boundary (the harness's handshake), ending the deck."""
    return ["label           control_wait",
            "variable        control_tries equal 0",
            "label           control_poll",
            "include         control.in",
            'if "${control_step} >= $(step)" then "jump SELF ${control_return}"',
            "variable        control_tries equal ${control_tries}+1",
            f'if "${{control_tries}} > {CONTROL_TRIES}" then &',
            '                "print \'ERROR: no control.in from the harness for step $(step)\'" "quit 3"',
            f'if "${{control_tries}} <= {CONTROL_SHORT_TRIES}" then "shell sleep {CONTROL_SLEEP_SHORT:g}" '
            f'else "shell sleep {CONTROL_SLEEP_LONG:g}"',
            "jump            SELF control_poll",
            "label           end_of_deck"]


# ---------------------------------------------------------------------------- the run folder
def run_folder_name(scene: Scene) -> str:
    return f"{scene.name or scene.case}-{scene.short_hash}"


def resolve_folder(scene: Scene, out_dir, exact: bool = False) -> Path:
    out = Path(out_dir)
    if exact or out.name == run_folder_name(scene):
        return out
    return out / run_folder_name(scene)


def write_folder(scene: Scene, out_dir, exact: bool, files: dict[str, str]) -> Path:
    """Write scene.toml and `files` (name: text, deck.in among them) into the scene's run
    folder, with its restart folder; return the deck's path.  Each file is written whole or not
    at all; a folder that cannot be written is a FileWriteError (exit code 1)."""
    folder = make_folder(refuse_other_run(scene, out_dir, exact))
    make_folder(folder / "restart")
    atomic_write(folder / "scene.toml", scene.to_toml())
    for name, text in files.items():
        atomic_write(folder / name, text)
    return folder / "deck.in"


def write_deck(scene: Scene, out_dir, exact: bool, plan_, plan, files) -> Path:
    """Write the scene's run folder (:func:`write_folder`) with the files ``files(p)`` (name:
    text) of its plan ``p``: ``plan_`` where it is the scene's, else ``plan(scene)``, made only
    after :func:`refuse_other_run` has passed the folder; return the deck's path."""
    refuse_other_run(scene, out_dir, exact)
    p = plan_ if plan_ is not None and plan_.scene == scene else plan(scene)
    return write_folder(scene, out_dir, exact, files(p))


#: Files that only a run leaves in its folder (a deck alone has none of them).
RUN_MARKS = ("summary.json", "state.json", "phases.txt", "restart/index.txt")


def other_run(folder, scene: Scene) -> str | None:
    """The name of the other scene whose run (finished or not) the folder holds, or None: a
    folder with a scene.toml of another scene and one of :data:`RUN_MARKS`."""
    folder = Path(folder)
    if not (folder / "scene.toml").is_file() or not any((folder / name).exists() for name in RUN_MARKS):
        return None
    try:
        held = Scene.load(folder / "scene.toml")
    except (OSError, ValueError):
        return "an unreadable scene.toml"
    if held.hash == scene.hash:
        return None
    return f"{held.name or held.case}, {held.short_hash}"


def refuse_other_run(scene: Scene, out_dir, exact: bool = False) -> Path:
    """The scene's run folder, unless it holds a run of another scene (:func:`other_run`): a
    RunFolderError (exit code 2), before anything is planned or written."""
    folder = resolve_folder(scene, out_dir, exact)
    other = other_run(folder, scene)
    if other is not None:
        raise RunFolderError(folder, f"holds a run of another scene ({other}); write the deck into another "
                             "folder, or delete this one")
    return folder


def holds(folder, files: dict[str, str]) -> bool:
    """Whether a folder's files are exactly these texts (name: text)."""
    folder = Path(folder)
    try:
        return all((folder / name).read_text() == text for name, text in files.items())
    except OSError:
        return False
