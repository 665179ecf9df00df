"""One command from scene to verdict: theory -> deck -> run -> extract -> compare -> report.

:func:`validate` runs the chain for one scene into a report folder (by default
``out/validate/<scene name>-<short hash>/``)::

    scene.toml        the scene, as validated
    theory.json       the theory's solution: summary and profiles at its Chebyshev nodes
    run/              the DEM run folder (dem/runfolder.py; summary.json is written last)
    profiles.h5       the DEM profiles (comparison/measure/store.py)
    comparison.json   distances and verdicts (comparison/bb/compare.py)
    profiles.png      DEM profiles beside the theory's
    sweep.png         s/p and delta against U: this run beside the theory curve
    report.md         what was run, with which versions; verdicts; figures; time per stage
    results.h5        all of it in one HDF5 file, with the scene, its hash and the versions
    stages.json       a marker per finished stage (its time, the scene hash)

Each stage is skipped when its output exists and is complete (its marker with this scene's
hash, or, for the run and the extraction, the complete ``summary.json`` / a ``profiles.h5`` of
this scene), unless a stage before it had to run again.  Every file is written to a temporary
name and renamed, so nothing half-written looks complete.
"""

from __future__ import annotations

import datetime
import functools
import json
import logging
import math
import os
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparison.bb.compare import FIGURE_PROFILES, Comparison, compare_run, plot_runs
from comparison.bb.report_validation import ReportData, render
from comparison.measure.consistency import run_checks
from comparison.measure.extract import extract_run
from comparison.measure.profiles import Profiles
from comparison.measure.store import QUANTITY_UNITS, STRESS_SIGN, hdf5_file, read_attrs
from dem.cases import case_of, plan, run, write_deck
from dem.process import LMP_ENV, find_lmp
from dem.progress import terminal_columns
from dem.runfolder import RunFolder
from theory import solve_scene
from theory.curves import against_u, u_grid
from theory.kit.errors import ParameterError, ShearbandError, SolverError
from theory.kit.files import atomic_write, make_folder, save_figure
from theory.kit.numfmt import format_pm, to_json
from theory.kit.provenance import versions, write_dataset, write_h5_attrs
from theory.kit.scene import Scene
from theory.modelfile import ModelSpec, load, solve_kwargs
from theory.solution import PROFILE_UNITS
from theory.uncertainty import solution_se

log = logging.getLogger(__name__)

DEFAULT_ROOT = Path("out") / "validate"
MARKERS = "stages.json"


def default_out(scene: Scene, root=DEFAULT_ROOT) -> Path:
    """``<root>/<scene name>-<short hash>``."""
    return Path(root) / f"{scene.name or scene.case}-{scene.short_hash}"


# ---------------------------------------------------------------------- small helpers
def cpu_seconds() -> float:
    """CPU time of this process and of its finished children (LAMMPS under mpirun included)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _json(obj) -> str:
    return to_json(obj)


def solution_record(sol) -> dict:
    rec = {"summary": sol.summary()}
    if sol.converged:
        rec["profiles"] = {k: np.asarray(getattr(sol, k), dtype=float).tolist() for k in ("y", "nu", "u", "T", "Q")}
    return rec


# ---------------------------------------------------------------------- the result
@dataclass
class StageRecord:
    name: str
    status: str            # "ran" or "skipped"
    seconds: float         # time of this stage in this call
    first_seconds: float   # time of the call that did the work
    note: str = ""


@dataclass
class Validation:
    """What :func:`validate` did: the report folder, each stage's record, the verdicts."""

    scene: Scene
    out: Path
    stages: list = field(default_factory=list)
    comparison: dict | None = None
    summary: dict | None = None

    @property
    def ran(self) -> list[str]:
        return [s.name for s in self.stages if s.status == "ran"]

    @property
    def skipped(self) -> list[str]:
        return [s.name for s in self.stages if s.status == "skipped"]

    @property
    def ok(self) -> bool:
        return bool(self.comparison and self.comparison.get("ok"))

    @property
    def report(self) -> Path:
        return self.out / "report.md"

    @property
    def results(self) -> Path:
        return self.out / "results.h5"

    def row(self) -> dict:
        """One line of a sweep: the scene's U, H and what the DEM and the theory give."""
        c = self.comparison or {}
        return summary_row(self.scene, c, self.summary or {}, self.out)


def summary_row(scene: Scene, comparison: dict, summary: dict, where) -> dict:
    rows = {r["quantity"]: r for r in comparison.get("rows", [])}
    sp, th = rows.get("s/p", {}), rows.get("delta/d", {})
    dem = comparison.get("dem", {})
    return {"name": scene.name, "case": scene.case, "U": scene.U, "H": scene.H, "psi": scene.psi,
            "scene_hash": scene.hash, "folder": str(where),
            "dem_stress_ratio": sp.get("dem"), "dem_stress_ratio_se": sp.get("dem_se"),
            "theory_stress_ratio": sp.get("theory"), "dem_thickness": th.get("dem"),
            "theory_thickness": th.get("theory"), "holdup_outside": dem.get("holdup_outside"),
            "verdicts": {k: r.get("verdict") for k, r in rows.items()}, "ok": comparison.get("ok"),
            "in_theory_regime": (summary.get("regime") or {}).get("in_theory_regime"),
            "t_production": summary.get("t_production"), "wall_time_s": summary.get("wall_time_s")}


# ---------------------------------------------------------------------- the chain
@dataclass(frozen=True)
class Stage:
    name: str
    done: Callable[["_Chain"], bool]
    body: Callable[["_Chain"], str]


def not_done_on(*errors: type[Exception]):
    """A stage's done-test that answers False (the stage is to run) where it raises one of
    ``errors``: the stage's output missing, unreadable or not what the test reads."""
    def wrap(test: Callable[["_Chain"], bool]) -> Callable[["_Chain"], bool]:
        @functools.wraps(test)
        def done(chain: "_Chain") -> bool:
            try:
                return test(chain)
            except errors:
                return False
        return done
    return wrap


class _Chain:
    def __init__(self, scene: Scene, out: Path, np_: int, launcher, progress: bool, reader: str, say,
                 model=None, run_dir: Path | None = None, own_say: bool = False, lmp=None):
        self.scene, self.out, self.np, self.launcher, self.lmp = scene, out, np_, launcher, lmp
        self.progress, self.reader, self.say = progress, reader, say
        self.own_say = own_say      # say is validate's own (stderr): the DEM run may draw its bar there
        self.model = model          # a theory.modelfile.ModelSpec, or None for the paper's forms
        self.run_dir = run_dir or out / "run"
        self.markers = self._read_markers()
        self.solution = None
        self.profiles = None
        self.comparison = None
        self.summary = None

    # markers --------------------------------------------------------------------------
    def _read_markers(self) -> dict:
        try:
            data = json.loads((self.out / MARKERS).read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    @property
    def model_hash(self) -> str:
        return self.model.hash if self.model is not None else ""

    def marked(self, stage: str) -> bool:
        m = self.markers.get(stage)
        return (isinstance(m, dict) and m.get("scene_hash") == self.scene.hash
                and m.get("model_hash", "") == self.model_hash)

    def mark(self, stage: str, seconds: float, note: str = "", cpu: float | None = None) -> None:
        self.markers[stage] = {"scene_hash": self.scene.hash, "model_hash": self.model_hash, "seconds": seconds,
                               "cpu_seconds": cpu, "note": note,
                               "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
        atomic_write(self.out / MARKERS, json.dumps(self.markers, indent=2) + "\n")

    def unmark_from(self, stage: str) -> None:
        for s in STAGES[STAGES.index(stage):]:
            self.markers.pop(s, None)
        atomic_write(self.out / MARKERS, json.dumps(self.markers, indent=2) + "\n")

    # whether each stage's output is complete for this scene (and model): the stage table's done-tests
    @not_done_on(OSError, ValueError, KeyError, TypeError)
    def theory_done(self) -> bool:
        return self.marked("theory") and self._load_theory() is not None

    @not_done_on(OSError, ValueError, ShearbandError)
    def deck_done(self) -> bool:
        return (self.marked("deck") and (self.run_dir / "deck.in").is_file()
                and Scene.load(self.run_dir / "scene.toml").hash == self.scene.hash)

    def run_done(self) -> bool:
        return RunFolder(self.run_dir).complete

    @not_done_on(OSError, ValueError, KeyError, ShearbandError)
    def extract_done(self) -> bool:
        f = self.out / "profiles.h5"
        return f.is_file() and read_attrs(f).get("scene_hash") == self.scene.hash

    @not_done_on(OSError, ValueError, AttributeError)
    def compare_done(self) -> bool:
        return self.marked("compare") and json.loads((self.out / "comparison.json").read_text()).get("rows") is not None

    def report_done(self) -> bool:
        return self.marked("report") and (self.out / "report.md").is_file() and (self.out / "results.h5").is_file()

    def _load_theory(self) -> dict | None:
        """theory.json of an earlier call, if it is this scene's."""
        data = json.loads((self.out / "theory.json").read_text())
        if (data["summary"].get("U") != self.scene.U or data.get("scene_hash") != self.scene.hash
                or data.get("model_hash", "") != self.model_hash):
            return None
        return data

    # what each stage hands on: its value of this call, or (stage skipped) what an earlier call stored
    def theory_solution(self):
        """The theory's Solution: this call's, or solved again when the theory stage was skipped
        (the solve is deterministic and takes a fraction of a second)."""
        if self.solution is None:
            self.solution = self._solve()
        return self.solution

    def _solve(self):
        return solve_scene(self.scene, self.model)

    def theory_se(self) -> dict | None:
        """s/p and delta/d errors of a calibrated theory (from the model file's covariance), else None."""
        if self.model is None:
            return None

        return solution_se(self.model, self.scene) or None

    def theory_record(self) -> dict:
        """Summary and profiles of the theory (:func:`solution_record`)."""
        if self.solution is not None:
            return solution_record(self.solution)
        return self._load_theory()

    def dem_profiles(self):
        if self.profiles is None:
            self.profiles = Profiles.from_hdf5(self.out / "profiles.h5")
        return self.profiles

    def dem_summary(self) -> dict:
        if self.summary is None:
            self.summary = RunFolder(self.run_dir).summary
        return self.summary

    def comparison_value(self):
        """The :class:`~comparison.bb.compare.Comparison`: this call's, or the one comparison.json holds."""
        if self.comparison is None:
            self.comparison = Comparison.from_dict(json.loads((self.out / "comparison.json").read_text()), self.scene)
        return self.comparison

    # stages -----------------------------------------------------------------------------
    def stage_theory(self):
        sol = self._solve()
        self.solution = sol
        rec = solution_record(sol)
        rec["scene_hash"] = self.scene.hash
        rec["model_hash"] = self.model_hash
        if self.model is not None:
            rec["model"] = self.model.summary()
        atomic_write(self.out / "theory.json", _json(rec) + "\n")
        if not sol.converged:
            raise SolverError(sol.status, f"the theory did not converge for scene {self.scene.name or self.scene.case} "
                              f"({sol.message}); no DEM run started")
        return f"s/p = {sol.stress_ratio:.5f}, delta/d = {sol.thickness:.4f} ({sol.nodes} nodes)"

    def stage_deck(self):
        if RunFolder(self.run_dir).complete:  # never rewrite the deck of a finished run
            return f"{self.run_dir / 'deck.in'} kept (the run in {self.run_dir} is complete)"
        deck = write_deck(self.scene, self.run_dir, exact=True)
        return str(deck)

    def stage_run(self):
        if RunFolder(self.run_dir).complete:   # a finished run (e.g. shared with another model): read back
            self.summary = RunFolder(self.run_dir).summary
            sp = self.summary["stress_ratio"]
            return f"s/p = {format_pm(sp['mean'], sp['se'])}: the complete run in {self.run_dir}, read back"
        # dem's display: a bar on a terminal, else lines among the stage lines (dem/progress.py)
        progress = self.progress and (True if self.own_say and terminal_columns() > 0
                                      else (lambda line: self.say(f"      {line}")))
        self.summary = run(self.scene, self.run_dir, np=self.np, launcher=self.launcher, progress=progress,
                           exact=True, lmp=self.lmp)
        sp = self.summary["stress_ratio"]
        how = self.launcher or f"mpirun -np {self.np}"
        return (f"s/p = {format_pm(sp['mean'], sp['se'])}, gap = {self.summary['gap']['mean']:.4f} d, "
                f"t_production = {self.summary['t_production']:.1f}, stop: {self.summary['stop_reason']}; "
                f"launched with {how}")

    def stage_extract(self):
        rf = RunFolder.open(self.run_dir)
        prof = extract_run(rf, reader=self.reader)
        checks = run_checks(prof, rf)
        prof.to_hdf5(self.out / "profiles.h5", {"scene": self.scene.to_toml(), "scene_hash": self.scene.hash,
                                                 "checks": json.dumps(checks, default=str)})
        self.profiles = prof
        return f"{prof.n_frames} frames, {len(prof.y)} bins; checks: " + ", ".join(
            f"{k} {'ok' if c.get('ok') else ('n/a' if c.get('ok') is None else 'FAILED')}" for k, c in checks.items())

    def stage_compare(self):
        rf = RunFolder.open(self.run_dir)
        c = compare_run(rf, self.dem_profiles(), solution=self.theory_solution(), theory_se=self.theory_se())
        ax = c.plot()
        save_figure(ax.figure, self.out / "profiles.png")
        self._sweep_figure(c)
        d = c.to_dict()
        d["figure_profiles"] = {k: np.asarray(v).tolist() for k, v in c.profiles.items()}
        atomic_write(self.out / "comparison.json", _json(d) + "\n")
        self.comparison = c
        fails = [r["quantity"] for r in c.rows if r["verdict"] == "fail"]
        return "all verdicts pass" if c.ok else f"fail: {', '.join(fails) or 'n/a'}"

    def _sweep_figure(self, c):
        import matplotlib

        matplotlib.use("Agg")


        s = self.scene
        curve = against_u(s.case, u_grid([s.U]), **solve_kwargs(self.model, s))
        curves = {f"{s.case} H={s.H:g}" if s.H else s.case: curve} if curve["U"] else {}
        axes = plot_runs([c], curves)
        save_figure(axes[0].figure, self.out / "sweep.png")

    def stage_report(self):
        data = ReportData(self.scene, self.dem_summary(), self.comparison_value(), self.theory_record()["summary"],
                          self.markers, _versions(self.dem_summary()), STAGES, _model_lines(self))
        write_results_h5(self)
        atomic_write(self.out / "report.md", render(data))
        return str(self.out / "report.md")


#: The chain, in order: each stage's name, its done-test (its output complete for this scene and
#: model, so that it is skipped) and its body (runs it; returns the line validate prints).
STAGE_TABLE = (
    Stage("theory", _Chain.theory_done, _Chain.stage_theory),    # theory.json
    Stage("deck", _Chain.deck_done, _Chain.stage_deck),          # run/deck.in (+ walls.data)
    Stage("run", _Chain.run_done, _Chain.stage_run),             # run/ (summary.json last)
    Stage("extract", _Chain.extract_done, _Chain.stage_extract),  # profiles.h5
    Stage("compare", _Chain.compare_done, _Chain.stage_compare),  # comparison.json, profiles.png, sweep.png
    Stage("report", _Chain.report_done, _Chain.stage_report),     # report.md, results.h5
)
#: The stages' names, in order.
STAGES = tuple(st.name for st in STAGE_TABLE)


#: The cases validate runs end to end: the DEM run, its extraction and the comparison with the BVP.
CHAINS = ("BB",)


def check_scene(scene: Scene, where: str = "") -> None:
    """What :func:`validate` asks of a scene, before any work: a [dem] table, case BB and walls
    that can be built (:func:`dem.plan` builds them); ``where`` (the scene's file) names the
    scene in a refusal.  ``sweep-dem`` and ``slurm`` ask it of every scene before the first runs."""
    if scene.dem is None:
        raise ParameterError("dem", None, f"scene {scene.name or scene.case} has no [dem] table: it is theory-only "
                             "(add a [dem] table, e.g. as in inputs/validate-bb-small.toml)", where)
    case_of(scene)  # a case the DEM runs
    if scene.case not in CHAINS:
        raise ParameterError("case", scene.case, f"has no validate chain (cases: {', '.join(CHAINS)}); an SS scene is "
                             "run by `shearband dem run` and compared by `shearband calibrate`", where)

    try:
        plan(scene)  # a scene whose walls cannot be built is refused here, before any stage
    except ParameterError as exc:
        if not where or exc.where:
            raise
        raise ParameterError(exc.name, exc.value, exc.allowed, where) from None


def validate(scene: Scene, out=None, *, np: int = 1, launcher=None, progress: bool = True,
             reader: str = "numpy", force: bool = False, say=None, model=None, lmp=None) -> Validation:
    """Run the chain for ``scene`` into ``out`` (default :func:`default_out`); return what was done.

    ``model`` (a :class:`theory.modelfile.ModelSpec`, or a model file's path) solves the theory
    with its forms; the report then goes to ``out/model-<model hash>/`` and the DEM run is the
    one in ``out/run`` (shared with the paper-model validation of the same scene: never run twice).

    ``np`` MPI ranks (``mpirun -np N``) or ``launcher`` (e.g. ``"srun --mpi=pmi2 -n 4"``) for the DEM;
    ``reader`` the dump parser of the extraction (``numpy`` or ``mdanalysis``, same frames);
    ``force`` runs every stage again except a complete DEM run.  ``say`` receives one line per
    stage and the DEM run's progress lines (default: stderr, where a terminal gets the run's
    bar); ``lmp`` the LAMMPS executable (:func:`dem.process.find_lmp`).
    """
    if not isinstance(scene, Scene):
        raise ParameterError("scene", type(scene).__name__, "must be a Scene (Scene.load('inputs/....toml'))")
    check_scene(scene)
    if isinstance(np, bool) or not isinstance(np, int) or np < 1:
        raise ParameterError("np", np, "must be a positive integer (MPI ranks)")
    if reader not in ("numpy", "mdanalysis"):
        raise ParameterError("reader", reader, "must be numpy or mdanalysis")

    if lmp is not None or os.environ.get(LMP_ENV):
        find_lmp(lmp)  # a LAMMPS named that is not there is refused before any stage
    out = Path(out) if out is not None else default_out(scene)
    run_dir = None
    if model is not None:
        model = model if isinstance(model, ModelSpec) else load(model)
        model.check_material(scene.e, scene.epsilon, where=scene.name or "scene")
        run_dir = out / "run"
        out = out / f"model-{model.hash[:12]}"
    if (out / "scene.toml").is_file():
        try:
            other = Scene.load(out / "scene.toml")
        except ParameterError:
            other = None
        if other is not None and other.hash != scene.hash:
            raise ParameterError("--out", str(out), f"holds the report of another scene ({other.name}, hash "
                                 f"{other.short_hash}); choose another folder")
    make_folder(out)
    atomic_write(out / "scene.toml", scene.to_toml())
    own_say = say is None
    if say is None:
        def say(line):
            print(line, file=sys.stderr, flush=True)

    chain = _Chain(scene, out, np, launcher, progress, reader, say, model=model, run_dir=run_dir, own_say=own_say,
                   lmp=lmp)
    result = Validation(scene, out)
    dirty = False
    label = scene.name or scene.case
    say(f"validate {label} ({scene.short_hash}) -> {out}"
        + (f" (theory: model file {model.path}; DEM run in {run_dir})" if model is not None else ""))
    for k, st in enumerate(STAGE_TABLE, 1):
        stage = st.name
        head = f"[{k}/{len(STAGE_TABLE)}] {stage:8}"
        skip = not dirty and st.done(chain) and not (force and stage != "run")
        if skip:
            first = float((chain.markers.get(stage) or {}).get("seconds", math.nan))
            if not chain.marked(stage):  # complete output made outside validate (e.g. shearband dem run)
                chain.mark(stage, first, "found complete")
            say(f"{head} skipped (complete; took {first:.1f} s when it ran)")
            if stage == "run":
                case = case_of(scene)
                if not case.is_current(chain.run_dir, case.plan(scene)):
                    say(f"      note: {chain.run_dir} was {case.stale_note}")
            result.stages.append(StageRecord(stage, "skipped", 0.0, first))
            continue
        dirty = True
        chain.unmark_from(stage)
        say(f"{head} ...")
        t0, c0 = time.perf_counter(), cpu_seconds()
        note = st.body(chain)
        dt, cpu = time.perf_counter() - t0, cpu_seconds() - c0
        chain.mark(stage, dt, note, cpu)
        say(f"{head} done in {dt:.1f} s (CPU {cpu:.1f} s): {note}")
        result.stages.append(StageRecord(stage, "ran", dt, dt, note))
    chain.markers = chain._read_markers()
    result.comparison = json.loads(_json(chain.comparison_value().to_dict()))   # as comparison.json has it
    result.summary = chain.dem_summary()
    return result


# ---------------------------------------------------------------------- report and results
def _model_lines(chain) -> list:
    m = chain.model
    if m is None:
        return ["- theory's forms: the paper's (g0 of Vescovi et al., f0 with coeff 26/15)"]
    summary = m.summary()
    g, f = summary["g0"], summary["f0"]
    f2 = summary.get("f2")
    f2_text = (f"f2 {f2['form']} " + ", ".join(f"{k} = {v:.5g}" for k, v in f2.items() if k != "form")
               if f2 else f"f2 scale {m.f2_scale:.4g}")
    return [f"- theory's forms: model file `{m.path}` (hash {m.hash[:12]}): g0 {g['form']} nu_s = {g['nu_s']:.5g}; "
            f"f0 {f['form']} " + ", ".join(f"{k} = {v:.5g}" for k, v in f.items() if k != "form")
            + f"; {f2_text}; DEM run `{chain.run_dir}`",
            f"- theory's walls: {m.walls_note(chain.scene)}"]


def _versions(summary: dict) -> dict:
    v = versions()
    lmp = ((summary or {}).get("versions") or {}).get("lammps")
    if lmp:
        v["lammps (run)"] = lmp
    return v


def write_results_h5(chain) -> Path:
    """results.h5: the theory's profiles, the DEM's and the figure's, every position on one
    origin, the theory's lower boundary (the plane tangent to the bottom wall's spheres)."""


    path = chain.out / "results.h5"
    theory, comp, prof = chain.theory_record(), chain.comparison_value(), chain.dem_profiles()
    y0 = float(comp.mapping["theory_y0_in_dem"])
    origin = {"origin": "the theory's lower boundary: the plane tangent to the bottom wall's spheres, "
                        "y_wall_bottom + wall_offset (origin_in_run) in the run's coordinates",
              "origin_in_run": y0}
    with hdf5_file(path) as h5:
        write_h5_attrs(h5, {"format": "shearband-validation/1",
                            "versions": json.dumps(_versions(chain.dem_summary()))}, scene=chain.scene)
        h5.attrs["stages"] = json.dumps(chain.markers)
        h5.attrs["units"] = "d, rho, p = 1; each dataset's units attribute"
        h5.attrs["stress_sign"] = STRESS_SIGN
        g = h5.create_group("theory")
        g.attrs["summary"] = _json(theory["summary"])
        for k, v in (theory.get("profiles") or {}).items():
            write_dataset(g, k, np.asarray(v, dtype=float), *PROFILE_UNITS[k], **(origin if k == "y" else {}))
        g = h5.create_group("dem")
        g.attrs["summary"] = _json(chain.dem_summary())
        write_dataset(g, "y", prof.y - y0, "d", "centres of the DEM bins: profiles.h5's y (the run's coordinates) "
                      "less origin_in_run", **origin)
        for k in ("nu", "u", "T", "sigma_xy", "sigma_yy"):
            try:
                values, se = getattr(prof, k), prof.se(k)
            except Exception:  # noqa: BLE001 - a run without contacts has no stresses
                continue
            units, what = QUANTITY_UNITS[k]
            write_dataset(g, k, values, units, f"DEM {what}")
            write_dataset(g, k + "_se", se, units, f"standard error (blocked over time) of the DEM {what}")
        g = h5.create_group("comparison")
        d = json.loads(_json(comp.to_dict()))
        g.attrs["rows"] = _json(d["rows"])
        g.attrs["mapping"] = _json(d.get("mapping", {}))
        g.attrs["ok"] = bool(comp.ok)
        for k, v in comp.profiles.items():
            write_dataset(g, k, np.asarray(v, dtype=float), *FIGURE_PROFILES[k],
                          **(origin if k in ("y", "theory_y") else {}))
    return path
