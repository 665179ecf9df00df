"""DEM beside theory: profiles from LAMMPS dumps, comparison, calibration of g0 and f0.

Public API (imports are lazy: MDAnalysis, h5py and matplotlib load only when used)::

    from comparison import extract, extract_run, compare_run, calibrate_runs, Profiles
    prof = extract_run("runs/BB-abc123")            # a finished run folder (summary.json)
    prof = extract(["a.dump", "b.dump.gz"], contacts=["a.contacts"], bin_width=0.25, dt=3e-4)
    prof.nu, prof.u, prof.T, prof.sigma_xy, prof.sigma_yy, prof.se("T"), prof.sigma   # per bin
    prof.to_hdf5("profiles.h5"); (prof_a + prof_b)   # sums merge
    c = compare_run("runs/BB-abc123"); print(c.markdown()); c.plot()
    cal = calibrate_runs(["runs/..."]); cal.g0_fit.values, cal.f0_fit.se

Command line: ``shearband extract``, ``shearband compare``, ``shearband calibrate``.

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

_WHERE = {"extract": "extract", "extract_run": "extract", "Extraction": "extract", "Profiles": "profiles",
          "compare": "compare", "compare_run": "compare", "calibrate_runs": "calibrate",
          "DumpError": "errors", "RunFolderError": "errors"}


def __getattr__(name):
    if name == "RunFolder":
        from dem.runfolder import RunFolder

        return RunFolder
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module 'comparison' has no attribute {name!r}")
