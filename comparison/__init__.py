"""DEM beside theory: profiles from LAMMPS dumps, comparison, calibration of g0 and f0.

Public API (imports are lazy: MDAnalysis, h5py and matplotlib load only when used)::

    from comparison import extract, extract_run, compare_run, calibrate_runs, Profiles
    prof = extract_run("runs/BB-abc123")            # a finished run folder (summary.json)
    prof = extract(["a.dump", "b.dump.gz"], contacts=["a.contacts"], bin_width=0.25, dt=3e-4)
    prof.nu, prof.u, prof.T, prof.sigma_xy, prof.sigma_yy, prof.se("T"), prof.sigma   # per bin
    prof.to_hdf5("profiles.h5"); (prof_a + prof_b)   # sums merge
    c = compare_run("runs/BB-abc123"); print(c.markdown()); c.plot()
    cal = calibrate_runs(["runs/..."]); cal.g0_fit.values, cal.f0_fit.se

Command line: ``shearband extract`` (:mod:`~comparison.cli.measure`), ``compare``, ``decompose``,
``bands`` (:mod:`~comparison.cli.bb`), ``calibrate`` (:mod:`~comparison.cli.ss`); ``validate``,
``sweep-dem``, ``slurm``, ``gather`` (:mod:`~comparison.cli.pipeline`); the ``shearband`` command
itself is :func:`comparison.cli.main.main`.

Modules: :mod:`~comparison.measure.reader` (dumps through MDAnalysis, box origin and precision
corrected; contact dumps), :mod:`~comparison.measure.slabs` (exact sphere/slab volumes, branch-vector
fractions), :mod:`~comparison.measure.profiles` (block sums, temperature about the local mean,
kinetic + contact stress), :mod:`~comparison.measure.blocking` (correlated standard errors),
:mod:`~comparison.measure.extract`, :mod:`~comparison.measure.consistency` (volume, fix ave/chunk, momentum
balance), :mod:`~comparison.measure.store` (HDF5), :mod:`~comparison.bb.compare` (boundary mapping,
distances, verdicts, figures), :mod:`~comparison.bb.calibrate_bins`; run folders are read through
:class:`dem.RunFolder` (dem/runfolder.py).
"""

__all__ = ["extract", "extract_run", "Extraction", "Profiles", "compare", "compare_run", "calibrate_runs",
           "RunFolder", "DumpError", "RunFolderError"]


def __getattr__(name):
    # lazy, so that ``import comparison`` loads neither h5py nor MDAnalysis nor matplotlib (absolute
    # imports: ``from . import extract`` would ask this function for the submodule again)
    if name in ("extract", "extract_run", "Extraction"):
        import comparison.measure.extract as module
    elif name == "Profiles":
        import comparison.measure.profiles as module
    elif name in ("compare", "compare_run"):
        import comparison.bb.compare as module
    elif name == "calibrate_runs":
        import comparison.bb.calibrate_bins as module
    elif name == "RunFolder":
        import dem.runfolder as module
    elif name in ("DumpError", "RunFolderError"):
        import theory.kit.errors as module  # RunFolderError is dem's
    else:
        raise AttributeError(f"module 'comparison' has no attribute {name!r}")
    return getattr(module, name)
