"""Time of a calibration from homogeneous-shear (SS) runs: a set of synthetic runs, end to end.

    python benchmarks/bench_calibrate.py              # 10 runs, I from 0.01 to 0.5, 3 repeats
    python benchmarks/bench_calibrate.py --runs 20 --repeat 5

The runs are made by the test generator (tests/ss_synthetic.py: the theory with known g0/f0
plus noise of 1 % on s/p); each repeat times ``shearband calibrate RUNS --out DIR`` in this
process: reading, the fit, the extra-parameter fits, the predictions with their errors, and
writing model.toml, calibration.md, calibration.png and calibration.json.  Prints the fit time,
the whole time, and the median of the repeats (target: under 5 s for 10 runs).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import ROOT, run_with_page
from comparison.ss import fit as hom
from comparison.ss.calibrate import calibrate_homogeneous
from theory.model import F0Paper, G0Paper

sys.path.insert(0, str(ROOT / "tests"))      # the tests' made-up SS runs (tests/ is no package)
from ss_synthetic import make_runs  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    whole, fits = [], []
    with tempfile.TemporaryDirectory() as tmp:
        folders = make_runs(Path(tmp) / "runs", np.geomspace(0.01, 0.5, a.runs), g0=G0Paper(0.6),
                            f0=F0Paper(coeff=2.4), seed=1)
        cpu = []
        for k in range(a.repeat):
            t0 = time.perf_counter()
            pts = hom.SSPoints.from_runs([hom.read_ss_run(f) for f in folders], 0.7, 0.53)
            hom.fit(pts, 0.7, 0.53)
            t1, c1 = time.perf_counter(), time.process_time()
            cal = calibrate_homogeneous(folders)
            t2 = time.perf_counter()
            cal.write(Path(tmp) / f"out{k}")
            t3, c3 = time.perf_counter(), time.process_time()
            fits.append(t1 - t0)
            whole.append(t3 - t1)
            cpu.append(c3 - c1)
            print(f"repeat {k + 1}: fit {t1 - t0:.3f} s; calibration (fit, extra fits, predictions) {t2 - t1:.2f} s; "
                  f"writing model.toml, report and figure {t3 - t2:.2f} s; whole {t3 - t1:.2f} s wall, "
                  f"{c3 - c1:.2f} s CPU")
    print(f"{a.runs} runs: median fit {statistics.median(fits):.3f} s; median calibration with its report "
          f"{statistics.median(whole):.2f} s wall, {statistics.median(cpu):.2f} s CPU (target < 5 s)")
    return 0


if __name__ == "__main__":
    run_with_page("bench-calibrate", "Calibration from homogeneous-shear runs: time and recovery", main)
