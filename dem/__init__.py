"""DEM of steady plane shear between bumpy walls at fixed pressure, with LAMMPS.

Public API::

    from dem import write_deck, run, RunFolder
    deck = write_deck(scene, "runs")            # runs/<name>-<hash>/deck.in (+ walls.data, scene.toml)
    summary = run(scene, "runs", np=2)          # runs it (or resumes it, or reads it back)
    RunFolder(deck.parent).complete, .summary, .scene

Units: d = rho = p = 1 (LAMMPS units lj).  The run-folder layout is documented in
``dem/RUNFOLDER.md``.
"""

from dem.bb.deck import plan, render_deck, write_deck
from theory.kit.errors import LammpsError, RunFolderError
from dem.runfolder import RunFolder
from dem.runner import run

__all__ = ["write_deck", "run", "RunFolder", "plan", "render_deck", "LammpsError", "RunFolderError"]
