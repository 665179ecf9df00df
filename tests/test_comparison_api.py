"""The package's surface: lazy imports, results that are hard to misuse, plots."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

RUN = Path(__file__).parent / "data" / "comparison" / "run"


def test_importing_the_cli_loads_no_heavy_module():
    code = ("import sys, comparison.cli.main; comparison.cli.main.build_parser(); import comparison; "
            "print([m for m in ('MDAnalysis', 'h5py', 'matplotlib', 'scipy', 'numba') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_plots_return_axes(tmp_path):
    pytest.importorskip("MDAnalysis")
    import matplotlib

    matplotlib.use("Agg")
    from comparison import extract_run

    prof = extract_run(RUN, bin_width=0.5)
    ax = prof.plot()
    assert ax.get_xlabel() == "y / d" and len(ax.containers) == 3
    with pytest.raises(Exception):
        prof.se("no_such_profile")
    with pytest.raises(AttributeError):
        prof.no_such_attribute
    assert "bins=" in repr(prof)


def test_reading_the_stress_of_a_run_without_contacts(tmp_path):
    pytest.importorskip("MDAnalysis")
    from theory.kit.errors import NotComputedError
    from comparison.measure.extract import extract

    prof = extract(RUN / "production.dump.gz", dt=3e-4)
    assert not prof.has_stress
    assert np.all(np.isnan(prof.sigma_yy))
    with pytest.raises(NotComputedError, match="contact dump"):
        prof.check_stress()
