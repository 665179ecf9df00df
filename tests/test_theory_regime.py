"""The thin-band regime flag: bands thinner than THIN_BAND_THICKNESS d are outside the continuum."""

import json
import math
import subprocess
import sys

import pytest
import scipy.optimize

from theory import solve
from theory import solver as S


def test_threshold_is_one_diameter():
    assert S.THIN_BAND_THICKNESS == 1.0


@pytest.mark.parametrize("case", ["EE", "BE"])
def test_flag_appears_exactly_below_the_threshold(case):
    """Find the U at which delta = THIN_BAND_THICKNESS; the flag is set just below it, not above."""
    lo, hi = (0.1, 0.3) if case == "EE" else (0.2, 0.3)

    def excess(log_u):
        sol = solve(case, math.exp(log_u), tol=1e-12)
        assert sol.converged
        return sol.thickness - S.THIN_BAND_THICKNESS

    u_star = math.exp(scipy.optimize.brentq(excess, math.log(lo), math.log(hi), xtol=1e-10))
    below, above = solve(case, u_star * (1 - 1e-6), tol=1e-12), solve(case, u_star * (1 + 1e-6), tol=1e-12)
    assert below.converged and above.converged  # the flag does not change the numerical status
    assert below.thickness < S.THIN_BAND_THICKNESS < above.thickness
    assert below.regime == "thin_band" and above.regime == "continuum"
    assert "continuum assumption" in below.regime_message and above.regime_message == ""


def test_ee_at_a_thousandth_says_the_continuum_fails():
    sol = solve("EE", 1e-3)
    assert sol.converged and sol.thickness < 1e-3
    assert sol.regime == "thin_band" and "fails" in sol.regime_message
    assert "regime thin_band" in sol.report()


def test_thick_bands_are_continuum():
    for case in ("EE", "BE", "BB"):
        sol = solve(case, 1.0)
        assert sol.regime == "continuum" and sol.summary()["regime"] == "continuum"


def test_cli_json_carries_the_regime():
    r = subprocess.run([sys.executable, "-c", "import sys; from comparison.cli.main import main; sys.exit(main())",
                        "solve", "--case", "EE", "--U", "1e-3", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["status"] == "converged" and out["regime"] == "thin_band"
    assert out["thin_band_threshold"] == 1.0 and "continuum assumption" in out["regime_message"]
