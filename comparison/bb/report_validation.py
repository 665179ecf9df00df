"""``report.md`` of a validate folder: what was run, with which versions, the verdicts, the
regime of the DEM run, the walls and the energy balance, the figures and the time of each stage.

:func:`render` takes a :class:`ReportData` (values, not files) and joins its sections.  The
report grows by one function: a section is ``f(data) -> list of lines``, listed in
:data:`SECTIONS` (a block of the comparison, as its walls and energy balance, is drawn by one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from comparison.bb.compare import TOLERANCES, markdown_table, tolerance_lines
from comparison.bb.walls import markdown
from theory.kit.numfmt import num


@dataclass
class ReportData:
    """What the report shows: the scene, the DEM summary (summary.json), the
    :class:`~comparison.bb.compare.Comparison`, the theory's summary, the stage markers, the
    versions and the names of the stages in order."""

    scene: object
    summary: dict
    comparison: object
    theory: dict
    markers: dict
    versions: dict
    stages: tuple = ()
    model_lines: list = field(default_factory=list)   # the theory's forms (paper's, or a model file's)


def _head(r: ReportData) -> list[str]:
    s = r.scene
    verdict = "all verdicts pass" if r.comparison.ok else "some verdicts fail or are n/a"
    return [f"# Validation: {s.name or s.case} ({s.short_hash})", "",
            f"**{verdict}**; DEM in the regime of the theory: "
            f"{'yes' if r.summary['regime'].get('in_theory_regime') else 'NO'}.", ""]


def _what_was_run(r: ReportData) -> list[str]:
    s, summ, th = r.scene, r.summary, r.theory
    lines = ["## What was run", "",
             f"- scene: `{s.name}`, hash `{s.hash}`",
             f"- case {s.case}, U = {s.U:g} (p/rho)^1/2, H = {num(s.H)}, psi = {num(s.psi)}, e = {s.e:g}, "
             f"mu = {num(s.mu)}, epsilon = {s.epsilon:g}, nu_s = {s.nu_s:g}",
             f"- DEM: wall_area = {s.dem.wall_area:g} d^2, stiffness = {s.dem.stiffness:g} p d, "
             f"dt = t_c/{s.dem.timestep:g}, target_se = {s.dem.target_se:g}, max_time = {s.dem.max_time:g}, "
             f"seed = {s.seed}, {summ['n_flow']} flowing and {summ['n_wall']} wall spheres",
             f"- DEM production {summ['t_production']:.1f} d (rho/p)^1/2 after steady state at t = "
             f"{summ['t_steady']:.1f}; stop: {summ['stop_reason']}; {summ['steps']} steps; "
             f"LAMMPS wall time {summ['wall_time_s']:.1f} s",
             f"- theory: status {th['status']}, {th['nodes']} nodes, residual {num(th.get('residual'), '.1e')}",
             *r.model_lines, "", "Versions:", ""]
    return lines + [f"- {k}: {v}" for k, v in r.versions.items()] + [""]


def _verdicts(r: ReportData) -> list[str]:
    table = markdown_table([r.comparison])
    lines = ["## Verdicts", "", table]
    if "| ≥ " in table:
        lines += ["≥: a standard error the run could not confirm (summary.json `se_reliable` false: its "
                  "blocking estimates had not levelled off within the production, or the series holds "
                  "fewer than 50 independent samples), so a lower bound.", ""]
    lines += tolerance_lines(TOLERANCES)
    lines += ["", f"Fraction of the hold-up outside the theory's gap: "
              f"{num(r.comparison.dem.get('holdup_outside'), '.3f')}.", ""]
    return lines


def _walls(r: ReportData) -> list[str]:
    return markdown(getattr(r.comparison, "walls", None), getattr(r.comparison, "energy", None))


def _regime(r: ReportData) -> list[str]:
    return ["Regime of the DEM run:", ""] + [f"- {k}: {v}" for k, v in r.summary["regime"].items()] + [""]


def _figures(r: ReportData) -> list[str]:
    return ["## Figures", "", "![profiles](profiles.png)", "", "![s/p and delta against U](sweep.png)", ""]


def _timing(r: ReportData) -> list[str]:
    lines = ["## Time in each stage", "",
             "Wall time, and CPU time of the harness and of LAMMPS (all MPI ranks): on an otherwise idle machine "
             "the wall time of the run stage is about its CPU time divided by the ranks.", "",
             "| stage | seconds | CPU seconds | when | note |", "|---|---|---|---|---|"]
    for st in r.stages:
        m = r.markers.get(st) or {}
        if st == "report":
            lines.append("| report | (this file) | | | |")
            continue
        note = str(m.get("note", "")).replace("|", "/")
        lines.append(f"| {st} | {num(m.get('seconds'), '.1f')} | {num(m.get('cpu_seconds'), '.1f')} | "
                     f"{m.get('finished', '')} | {note} |")
    return lines + ["", "Files: `theory.json`, `run/` (DEM run folder), `profiles.h5`, `comparison.json`, "
                    "`results.h5` (all results, with the scene, its hash and the versions as attributes).", ""]


#: The sections of report.md, in order.
SECTIONS: list[Callable[[ReportData], list[str]]] = [_head, _what_was_run, _verdicts, _regime, _walls, _figures,
                                                     _timing]


def render(data: ReportData) -> str:
    lines = []
    for section in SECTIONS:
        lines += section(data)
    return "\n".join(lines)
