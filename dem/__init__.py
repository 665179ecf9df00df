"""DEM of steady granular shear with LAMMPS: plane shear between bumpy walls (case BB, dem/bb)
and homogeneous simple shear (case SS, dem/ss), at fixed pressure.

Public API (imports are lazy: ``import dem.runfolder`` loads no case)::

    from dem import write_deck, run, RunFolder
    deck = write_deck(scene, "runs")            # runs/<name>-<hash>/deck.in (+ walls.data, scene.toml)
    summary = run(scene, "runs", np=2)          # runs it (or resumes it, or reads it back)
    RunFolder(deck.parent).complete, .summary, .scene

The engine (runner, process, runfolder, control, stats, progress) receives a case
(:class:`dem.case.Case`) and never imports one; dem/cases.py names the cases.  Units: d = rho =
p = 1 (LAMMPS units lj).  The run-folder layout is documented in ``dem/RUNFOLDER.md``.
"""

__all__ = ["write_deck", "run", "plan", "case_of", "RunFolder", "LammpsError", "RunFolderError"]


def __getattr__(name):
    if name in ("write_deck", "run", "plan", "case_of"):
        import dem.cases as module
    elif name == "RunFolder":
        import dem.runfolder as module
    elif name in ("LammpsError", "RunFolderError"):
        import theory.kit.errors as module
    else:
        raise AttributeError(f"module 'dem' has no attribute {name!r}")
    return getattr(module, name)
