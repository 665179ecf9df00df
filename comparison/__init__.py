"""DEM beside theory: profiles from LAMMPS dumps, comparison, calibration of g0 and f0.

Public API (imports are lazy: MDAnalysis, h5py and matplotlib load only when used)::

    from comparison import extract, extract_run, compare_run, calibrate_runs, Profiles
    prof = extract_run("runs/BB-abc123")            # a finished run folder (summary.json)
    prof = extract(["a.dump", "b.dump.gz"], contacts=["a.contacts"], bin_width=0.25, dt=3e-4)
    prof.nu, prof.u, prof.T, prof.sigma_xy, prof.sigma_yy, prof.se("T"), prof.sigma   # per bin
    prof.to_hdf5("profiles.h5"); (prof_a + prof_b)   # sums merge
    c = compare_run("runs/BB-abc123"); print(c.markdown()); c.plot()
    cal = calibrate_runs(["runs/..."]); cal.g0_fit.values, cal.f0_fit.se

Command line: ``shearband extract``, ``compare``, ``calibrate``, ``bands`` (:mod:`~comparison.commands`);
``validate``, ``sweep-dem``, ``slurm``, ``gather`` (:mod:`~comparison.pipeline`); the ``shearband``
command itself is :func:`comparison.cli.main`.

Modules: :mod:`~comparison.reader` (dumps through MDAnalysis, box origin and precision
corrected; contact dumps), :mod:`~comparison.slabs` (exact sphere/slab volumes, branch-vector
fractions), :mod:`~comparison.profiles` (block sums, temperature about the local mean,
kinetic + contact stress), :mod:`~comparison.blocking` (correlated standard errors),
:mod:`~comparison.extract`, :mod:`~comparison.checks` (volume, fix ave/chunk, momentum
balance), :mod:`~comparison.store` (HDF5), :mod:`~comparison.compare` (boundary mapping,
distances, verdicts, figures), :mod:`~comparison.calibrate`; run folders are read through
:class:`dem.RunFolder` (dem/runfolder.py).
"""

__all__ = ["extract", "extract_run", "Extraction", "Profiles", "compare", "compare_run", "calibrate_runs",
           "RunFolder", "DumpError", "RunFolderError"]


def __getattr__(name):
    # lazy, so that ``import comparison`` loads neither h5py nor MDAnalysis nor matplotlib
    if name in ("extract", "extract_run", "Extraction"):
        from .extract import Extraction, extract, extract_run
        return {"extract": extract, "extract_run": extract_run, "Extraction": Extraction}[name]
    if name == "Profiles":
        from .profiles import Profiles
        return Profiles
    if name in ("compare", "compare_run"):
        from .compare import compare, compare_run
        return compare if name == "compare" else compare_run
    if name == "calibrate_runs":
        from .calibrate import calibrate_runs
        return calibrate_runs
    if name == "RunFolder":
        from dem.runfolder import RunFolder
        return RunFolder
    if name in ("DumpError", "RunFolderError"):
        from .errors import DumpError, RunFolderError   # RunFolderError is dem's
        return DumpError if name == "DumpError" else RunFolderError
    raise AttributeError(f"module 'comparison' has no attribute {name!r}")
