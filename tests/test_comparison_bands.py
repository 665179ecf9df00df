"""Band thickness of BB profiles (comparison/bb/bands/), on profiles built by hand with known
answers, the theory's split profile against the hold-up, the short real run of
tests/data/comparison, and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from comparison.bb import bands
from theory.kit.errors import ParameterError

RUN = Path(__file__).parent / "data" / "comparison" / "run"
NU_BED = 0.99 * 0.587


def _bins(delta, width=0.25, offset=0.0):
    """Bin centres as the extraction makes them: a little beyond both walls."""
    return np.arange(-1.0 + offset + width / 2, delta + 1.0, width)


def _piecewise(y, delta, b0, b1, U=1.0, slip=0.0):
    """Linear band of thickness b0 at the bottom, b1 at the top, plateau at U/2 between."""
    lo = slip + (U / 2 - slip) * y / b0
    hi = U / 2 + (U / 2 - slip) * (y - (delta - b1)) / b1
    return np.where(y < b0, lo, np.where(y > delta - b1, hi, U / 2))


@pytest.mark.parametrize("delta,offset", [(36.0, 0.0), (21.3, 0.1)])
def test_linear_profile_gives_the_full_gap(delta, offset):
    y = _bins(delta, offset=offset)
    u = 2.0 * y / delta                        # uniform shear, u(0) = 0, u(delta) = 2
    nu = np.full_like(y, 0.57)                 # below nu_bed everywhere
    r = bands.band_widths(y, u, nu, delta, nu_bed=NU_BED)
    for side in ("bottom", "top"):
        for d in bands.DEFINITIONS:
            assert r[side][d] == pytest.approx(delta / 2, abs=0.011), (side, d)
    assert sum(r["band"][d] for d in bands.DEFINITIONS) * 2 / 4 == pytest.approx(delta, abs=0.02)
    assert r["rate_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert r["sheared"]["participation"] == pytest.approx(delta, abs=0.01)
    assert r["sheared"]["above_fraction"] == pytest.approx(delta, abs=0.01)
    assert r["sheared"]["centroid"] == pytest.approx(delta / 2, abs=0.01)
    assert r["nu_centre"] == pytest.approx(0.57, abs=1e-12)
    assert not r["bed_by_rate"] and not r["bed_by_nu"]


def test_band_on_a_plateau_has_its_hand_built_thickness():
    delta, b0, b1 = 36.0, 4.0, 7.0
    y = _bins(delta)
    u = _piecewise(y, delta, b0, b1, U=1.0, slip=0.05)
    nu = np.where((y > b0) & (y < delta - b1), 0.586, 0.55)
    r = bands.band_widths(y, u, nu, delta, nu_bed=NU_BED, smooth=1.0)
    for d in ("integral", "u90", "rate"):
        assert r["bottom"][d] == pytest.approx(b0, abs=0.02), d
        assert r["top"][d] == pytest.approx(b1, abs=0.02), d
    # nu: the running mean over `smooth` moves the edge of a step by at most smooth / 2
    assert abs(r["bottom"]["nu"] - b0) <= 0.5 and abs(r["top"]["nu"] - b1) <= 0.5
    assert r["bed_by_rate"] and r["bed_by_nu"]
    assert r["u_wall_bottom"] == pytest.approx(0.05, abs=1e-9)    # slip is not part of the band
    assert r["rate_centre"] == pytest.approx(0.0, abs=1e-12)
    # sheared width: each band edge next to the plateau is a step of the rate blurred over 1 d
    # (a linear ramp), which takes 1/6 d off int r^2; the rates are 0.45/b0 and 0.45/b1.  Fine bins,
    # so that the kinks are not smeared by the binning as well.
    yf = _bins(delta, width=0.05)
    r = bands.band_widths(yf, _piecewise(yf, delta, b0, b1, U=1.0, slip=0.05), np.full_like(yf, 0.57), delta,
                          nu_bed=NU_BED)
    r0, r1 = 0.45 / b0, 0.45 / b1
    assert r["sheared"]["participation"] == pytest.approx(0.9 ** 2 / (r0 ** 2 * (b0 - 1 / 6) + r1 ** 2 * (b1 - 1 / 6)),
                                                          abs=0.01)
    # above half the largest rate (r0): all of the bottom band; the top band's ramp crosses r0/2 at
    # 0.5 r0 / r1 of its rise, 0.375 d inside the band
    assert r["sheared"]["above_fraction"] == pytest.approx(b0 + b1 - (0.5 * r0 / r1 - 0.5), abs=0.02)
    fine = bands.band_widths(y, u, nu, delta, nu_bed=NU_BED, smooth=0.25)
    assert abs(fine["bottom"]["nu"] - b0) <= 0.13 and abs(fine["top"]["nu"] - b1) <= 0.13


def test_exponential_band_against_closed_forms():
    # u = (U/2)(1 - exp(-y/l)) from each wall: integral thickness 2 l, u90 = l ln 10 / 0.9,
    # rate (wall value = mean over the first d) falls to half at y = 0.5 + l ln 2 (for l >> d^2 effects
    # the centred difference of an exponential is the exponential times sinh(1/2l)/(1/2l))
    delta, l = 40.0, 2.0
    y = _bins(delta, width=0.05)
    f = lambda s: 0.5 * (1 - np.exp(-s / l))
    u = np.where(y < delta / 2, f(y), 1.0 - f(delta - y))
    nu = np.full_like(y, 0.57)
    r = bands.band_widths(y, u, nu, delta, nu_bed=NU_BED, smooth=1.0)
    assert r["bottom"]["integral"] == pytest.approx(2 * l, rel=2e-3)
    assert r["bottom"]["u90"] == pytest.approx(l * math.log(10) / 0.9, abs=0.02)
    # wall rate: (f(1) - f(0))/1; centred rate at s: exp(-s/l) (U/2) 2 sinh(1/(2l)); half of the wall value
    wall = f(1.0) - f(0.0)
    s_half = -l * math.log(0.5 * wall / (0.5 * 2 * math.sinh(1 / (2 * l))))
    assert r["bottom"]["rate"] == pytest.approx(s_half, abs=0.02)
    assert r["top"]["integral"] == pytest.approx(r["bottom"]["integral"], abs=1e-6)
    assert r["band"]["nu"] == pytest.approx(delta / 2)                 # no dense centre: no bed


def test_theory_split_profile_holds_H_and_fills_the_gap():
    from theory import solve
    from theory.transition import transition

    H, U = 40.0, 1.0
    mat = dict(psi=math.pi / 4, e=0.7, epsilon=0.53, nu_s=0.587)
    tr = transition(H, np.array([U]), **mat)
    be = solve("BE", U / 2, **mat)
    y, u, nu, delta = bands.composite_profile(be, float(tr.bed_thickness[0]), U)
    assert delta == pytest.approx(2 * be.thickness + tr.bed_thickness[0])
    assert 6 / math.pi * np.trapezoid(nu, y) == pytest.approx(H, rel=2e-3)   # the hold-up, by definition
    assert u[0] == pytest.approx(be.slip_top, abs=1e-9) and u[-1] == pytest.approx(U - be.slip_top, abs=1e-9)
    r = bands.band_widths(y, u, nu, delta, nu_bed=tr.nu_bed)
    assert r["bed_by_rate"] and r["bed_by_nu"]
    assert r["u_centre"] == pytest.approx(U / 2, abs=1e-9)
    assert 0 < r["band"]["integral"] < be.thickness * 1.01


def test_spread_and_slope_by_hand():
    se, drift = bands.spread([1.0, 2.0, 3.0, 4.0])
    assert se == pytest.approx(math.sqrt(5 / 3) / 2)
    assert drift == pytest.approx(2.0)
    U = np.array([0.5, 1.0, 2.0, 3.0])
    b = 3.0 + 7.0 * U / 2
    assert bands.slope(U, b)[0] == pytest.approx(7.0)
    assert bands.slope(U, b, se=[0.1, 0.2, 0.1, 0.3])[0] == pytest.approx(7.0)


@pytest.mark.parametrize("kw,name", [
    (dict(delta=-1.0), "delta"),
    (dict(delta=math.nan), "delta"),
    (dict(nu_bed=1.2), "nu_bed"),
    (dict(rate_fraction=1.5), "rate_fraction"),
    (dict(smooth=0.0), "smooth"),
    (dict(smooth=20.0), "smooth"),
    (dict(centre=30.0), "centre"),
    (dict(u_fraction=1.0), "u_fraction"),
])
def test_bad_parameters_name_themselves(kw, name):
    delta = 36.0
    y = _bins(delta)
    args = dict(delta=delta, nu_bed=NU_BED)
    args.update(kw)
    with pytest.raises(ParameterError) as exc:
        bands.band_widths(y, y / delta, np.full_like(y, 0.57), args.pop("delta"), **args)
    assert exc.value.name == name
    assert "\n" not in str(exc.value)


def test_bad_profiles():
    y = _bins(36.0)
    with pytest.raises(ParameterError, match="same length"):
        bands.band_widths(y, y[:-1], np.full_like(y, 0.5), 36.0, nu_bed=NU_BED)
    with pytest.raises(ParameterError, match="at least 8"):
        bands.band_widths(y[:5], y[:5], y[:5], 36.0, nu_bed=NU_BED)


def test_real_run_measured_and_reported(tmp_path):
    if not (RUN / "summary.json").is_file():
        pytest.skip("tests/data/comparison/run missing")
    summary = json.loads((RUN / "summary.json").read_text())
    m = bands.measure_run(RUN, groups=4)
    # the window's s/p, gap and lift-off, by hand from walls.dat (its own column names) over
    # the rows after the steady-state time: (Fbot_x - Ftop_x) / 2A, gap - d
    names = (RUN / "walls.dat").read_text().splitlines()[1].lstrip("# ").split()
    rows = np.loadtxt(RUN / "walls.dat", ndmin=2)
    c = {n: rows[:, i] for i, n in enumerate(names)}
    k = c["time"] > summary["t_steady"]
    assert k.sum() >= 4
    area = summary["wall_area"]
    assert m["stress_ratio"] == pytest.approx(np.mean((c["Fbot_x"][k] - c["Ftop_x"][k]) / (2 * area)), rel=1e-12)
    assert m["delta"] == pytest.approx(np.mean(c["gap"][k] - 1.0), rel=1e-12)
    assert m["window"]["lift_rows"] == int(np.sum(c["Ftop_y"][k] <= 0))
    assert m["window"]["t_begin"] == c["time"][k][0] and m["window"]["t_end"] == c["time"][k][-1]
    yb, yt = summary["gap"]["y_wall_bottom"], summary["gap"]["y_wall_top"]
    assert m["delta"] == pytest.approx(yt - yb - 1.0, abs=1e-3)      # the top wall barely moves here
    w = m["whole"]
    for d in ("rate", "nu"):
        assert 0 < w["band"][d] <= m["delta"] / 2 + 1e-9
    assert all(math.isfinite(m["se"][f"band.{d}"]) for d in ("integral", "rate"))
    assert 0.3 < w["nu_centre"] < 0.65


def test_command_line(comparison_run, tmp_path, capsys):
    from comparison.cli.main import main

    run = comparison_run
    assert main(["bands", str(run), "--groups", "4", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "| U | s/p |" in out and "paper states 30 to 45" in out
    for n in ("bands.md", "bands.json", "bands.png", "bands-profiles.png"):
        assert (tmp_path / "o" / n).is_file()
    assert main(["bands", str(run), "--groups", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--groups" in err
    assert main(["bands", str(run), "--rate-fraction", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--rate-fraction" in err
    assert main(["bands", str(run), "--start", "-5", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--start" in err
    assert main(["bands", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nowhere" in err


def test_one_band_and_a_plug_against_the_other_wall():
    # a linear band of 10 d at the bottom wall; above it the layer moves with the top wall (U)
    delta, b = 36.0, 10.0
    y = _bins(delta, width=0.05)               # fine bins: the kink at b is not smeared by the binning
    u = np.where(y < b, y / b, 1.0)
    nu = np.where(y > b, 0.59, 0.56)
    r = bands.band_widths(y, u, nu, delta, nu_bed=NU_BED)
    assert r["plug"]["lo"] == pytest.approx(b, abs=0.02) and r["plug"]["hi"] == pytest.approx(delta)
    assert r["plug"]["u"] == pytest.approx(1.0, abs=1e-4)      # the kink at b is smeared over one bin (0.05 d)
    for d in ("integral", "u90", "rate"):
        assert r["bottom"][d] == pytest.approx(b, abs=0.02), d
    assert math.isnan(r["top"]["rate"])                                   # the top wall moves with the plug
    for d in ("integral", "u90", "rate"):
        assert r["band"][d] == r["bottom"][d]                              # the run's band is the one band
    assert math.isnan(r["top"]["integral"]) and math.isnan(r["top"]["u90"])   # no jump at the top wall
    assert r["jump_bottom"] == pytest.approx(1.0, abs=1e-4) and r["jump_top"] == pytest.approx(0.0, abs=1e-4)
    assert abs(r["bottom"]["nu"] - b) <= 0.5 and r["top"]["nu"] == pytest.approx(0.0)
    assert not r["bed_by_rate"] or r["rate_centre"] == pytest.approx(0.0)
    sh = r["sheared"]
    assert sh["participation"] == pytest.approx(b ** 2 / (b - 1 / 6), abs=0.01)
    assert sh["above_fraction"] == pytest.approx(b, abs=0.02)
    c = ((b - 0.5) ** 2 / 2 + (b - 0.5) / 3 + 1 / 12) / (b - 1 / 6)      # centroid of r^2, by hand
    assert sh["centroid"] == pytest.approx(c, abs=0.01)


def test_series_error_is_the_summary_one():
    """The bands' s/p and gap errors are those of summary.json (dem.stats.estimate)."""
    from dem import stats

    rng = np.random.default_rng(8)
    x = np.cumsum(rng.normal(size=600)) * 0.01 + 5.0
    x[10] = np.nan                                 # a missing row is left out
    mean, se = bands.series_se(x)
    e = stats.estimate(x[np.isfinite(x)])
    assert (mean, se) == (e.mean, e.se) and se > 0


