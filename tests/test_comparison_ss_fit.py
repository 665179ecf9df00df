"""Calibration from homogeneous-shear (SS) runs: known forms recovered from synthetic runs made with
them, honest errors, the f2 scale, hold-out, and model.toml read back by --model."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from comparison.ss import fit as hom
from comparison.ss.calibrate import calibrate_homogeneous, log_chance
from ss_synthetic import make_runs
from theory import modelfile
from theory.kit.errors import ParameterError
from theory.f2forms import F2Cutoff, F2Power, F2Scale
from theory.model import F0Paper, G0Paper, Model
from theory.simple_shear import at_inertial

ROOT = Path(__file__).resolve().parents[1]
I_SET = np.geomspace(0.01, 0.5, 10)
DATA = Path(__file__).resolve().parent / "data"
TRUE_G0, TRUE_F0 = G0Paper(0.600), F0Paper(coeff=2.4)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "comparison.cli.main", *args], capture_output=True, text=True, cwd=ROOT)


def _fit(folders, **kw):
    runs = [hom.read_ss_run(f) for f in folders]
    return hom.fit(hom.SSPoints.from_runs(runs, 0.7, 0.53), 0.7, 0.53, **kw)


def test_inversions_by_hand(tmp_path):
    # one exact run: p = 1, nu = 0.55, T = 0.02, s/p = 0.45, gamma_dot = 0.3
    folder = make_runs(tmp_path, [0.1], g0=TRUE_G0, f0=TRUE_F0, noise=False)[0]
    s = json.loads((folder / "summary.json").read_text())
    for q, v in (("volume_fraction", 0.55), ("temperature", 0.02), ("stress_ratio", 0.45), ("shear_rate", 0.3),
                 ("pressure_measured", 1.0)):
        s[q]["mean"] = v
    (folder / "summary.json").write_text(json.dumps(s))
    P = hom.SSPoints.from_runs([hom.read_ss_run(folder)], 0.7, 0.53)
    a1 = 3.4
    J = 0.85 + (np.pi / 4) * 1.1 * 1.7**2 / (24 - 0.3 * 10.3)
    a2, a3 = 8 * J / (5 * np.sqrt(np.pi)), 12 * (1 - 0.53**2) / np.sqrt(np.pi)
    assert P.g0[0] == pytest.approx(1 / (a1 * 0.55**2 * 0.02), rel=1e-13)         # p = f1 T
    assert P.f2[0] == pytest.approx(0.45 / (np.sqrt(0.02) * 0.3), rel=1e-13)        # s = f2 T^1/2 gamma_dot
    assert P.f0[0] == pytest.approx(a3 / a1 * 0.02 / (0.45 * 0.09), rel=1e-13)      # s gamma_dot = f3 T^3/2 / L
    assert P.f2_ratio[0] == pytest.approx(a1 / a2 * 0.45 * np.sqrt(0.02) / 0.3, rel=1e-13)


def test_exact_runs_give_the_exact_parameters(tmp_path):
    folders = make_runs(tmp_path, I_SET, g0=TRUE_G0, f0=TRUE_F0, noise=False)
    f = _fit(folders)
    assert f.values == pytest.approx([0.600, 2.4], rel=1e-7)
    assert f.chi2 < 1e-10
    # the points lie on the forms
    P = hom.SSPoints.from_runs([hom.read_ss_run(x) for x in folders], 0.7, 0.53)
    m = Model(0.7, 0.53, 0.6, g0=TRUE_G0, f0=TRUE_F0)
    np.testing.assert_allclose(P.g0, m.g0(P.nu), rtol=1e-6)
    np.testing.assert_allclose(P.f0, m.f0(P.nu), rtol=1e-9)
    np.testing.assert_allclose(P.f2_ratio, 1.0, rtol=1e-9)


def test_noisy_runs_recover_the_parameters_with_honest_errors(tmp_path):
    vals, ses, chi = [], [], []
    for seed in range(24):
        f = _fit(make_runs(tmp_path / str(seed), I_SET, g0=TRUE_G0, f0=TRUE_F0, seed=seed))
        assert f.status == "converged"
        vals.append(f.values)
        ses.append(f.se)
        chi.append(f.chi2_reduced)
    vals, ses = np.array(vals), np.array(ses)
    # each fit within 3.5 of its errors; the mean within 3 errors of the mean
    assert np.all(np.abs(vals - [0.6, 2.4]) < 3.5 * ses)
    assert np.all(np.abs(vals.mean(0) - [0.6, 2.4]) < 3 * ses.mean(0) / np.sqrt(len(vals)))
    # the reported errors are the scatter: 24 samples give the scatter to about 15 %
    ratio = vals.std(0, ddof=1) / ses.mean(0)
    assert np.all((ratio > 0.65) & (ratio < 1.45)), ratio
    assert 0.7 < np.mean(chi) < 1.3


@pytest.mark.long
def test_f2_scale_measured_and_fitted_when_freed(tmp_path):
    folders = make_runs(tmp_path, I_SET, g0=TRUE_G0, f0=TRUE_F0, f2_scale=1.2, seed=3)
    f = _fit(folders, free=("f2.scale",))
    k = f.names.index("f2.scale")
    assert abs(f.values[k] - 1.2) < 3 * f.se[k] and f.se[k] < 0.01
    assert abs(f.values[0] - 0.6) < 3 * f.se[0]
    assert _fit(folders, free=("f2_scale",)).values == pytest.approx(f.values, rel=1e-12)   # the other spelling
    assert _fit(folders).chi2_reduced < 3                 # g0 and f0 points alone are fine ...
    cal = calibrate_homogeneous(folders, free=())         # the minimal set: the forms cannot fit s/p
    assert cal.fit.chi2_reduced > 30                      # ... the f2 ratio among the residuals is not
    ratio = np.average(cal.points.f2_ratio, weights=cal.points.f2_ratio_se**-2)
    assert ratio == pytest.approx(1.2, abs=0.01)          # ... the f2 ratio says what is off
    v = cal.verdicts(of="fit")
    assert not v["met"] and v["misses"] and all(m["cause"] == "f2" for m in v["misses"])
    for m in v["misses"]:   # the first-order shares add up to the miss, and f2 holds nearly all of it
        assert m["quantity"] == "stress_ratio"
        assert sum(m["shares"]["stress_ratio"].values()) == pytest.approx(np.log1p(m["miss"]), abs=0.005)
        assert m["shares"]["stress_ratio"]["f2"] / sum(m["shares"]["stress_ratio"].values()) > 0.8
    freeing = {x["parameter"]: x for x in cal.extras}
    assert set(freeing) >= {"f2.scale", "f2.scale + f2.exponent", "f0.nu_c"}
    assert freeing["f2.scale"]["demanded"]
    # by default the rule frees it (and only it), and the calibrated theory is the true one within 1 %
    chosen = calibrate_homogeneous(folders)
    assert chosen.fit.names == ["g0.nu_s", "f0.coeff", "f2.scale"] and not chosen.paper_kept
    true = at_inertial(I_SET, Model(0.7, 0.53, 0.6, g0=TRUE_G0, f0=TRUE_F0, f2_scale=1.2))
    got = at_inertial(I_SET, chosen.model)
    np.testing.assert_allclose(got["stress_ratio"], true["stress_ratio"], rtol=0.01)
    np.testing.assert_allclose(got["nu"], true["nu"], atol=0.002)


@pytest.mark.long
def test_holdout_prediction_and_outputs(tmp_path):
    folders = make_runs(tmp_path / "runs", I_SET, g0=TRUE_G0, f0=TRUE_F0, seed=11)
    out = tmp_path / "cal"
    r = run_cli("calibrate", *map(str, folders[:8]), "--holdout", *map(str, folders[8:]), "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["holdout"] == [folders[8].name, folders[9].name]
    assert {Path(x).name for x in d["files"]} == {"model.toml", "calibration.md", "calibration.png",
                                                   "calibration.json"}
    after = {row["run"]: row for row in d["distance_after"]}
    for f in folders[8:]:                                 # held out: predicted within 3 %
        assert abs(after[f.name]["stress_ratio"]["relative"]) < 0.03
        assert abs(after[f.name]["nu"]["relative"]) < 0.03
    assert d["verdicts"]["met"]
    spec = modelfile.load(out / "model.toml")
    assert [x["role"] for x in spec.runs] == ["fit"] * 8 + ["holdout"] * 2
    assert all(len(x["scene_hash"]) == 64 for x in spec.runs)
    assert spec.fit["parameters"] == ["g0.nu_s", "f0.coeff"]
    assert "scipy" in (tomllib_load(out / "model.toml")["software"])
    # --model gives back the fitted theory at each I
    r = run_cli("simple-shear", "--I", *[str(x) for x in I_SET[8:]], "--model", str(out / "model.toml"), "--json")
    rows = json.loads(r.stdout)["rows"]
    want = at_inertial(I_SET[8:], spec.model())
    np.testing.assert_allclose([x["stress_ratio"] for x in rows], want["stress_ratio"], rtol=1e-12)
    np.testing.assert_allclose([x["stress_ratio"] for x in rows],
                               [after[f.name]["stress_ratio"]["theory"] for f in folders[8:]], rtol=1e-12)
    md = (out / "calibration.md").read_text()
    assert "holdout" in md and "chi2/dof" in md and "Met" in md


def tomllib_load(path):
    import tomllib

    return tomllib.loads(Path(path).read_text())


def test_flagged_runs_are_excluded_and_bad_input_refused(tmp_path):
    folders = make_runs(tmp_path, I_SET[:6], g0=TRUE_G0, f0=TRUE_F0, seed=2)
    s = json.loads((folders[0] / "summary.json").read_text())
    s["regime"] = {"in_theory_regime": False, "banded": True}
    (folders[0] / "summary.json").write_text(json.dumps(s))
    cal = calibrate_homogeneous(folders)
    assert [x["run"] for x in cal.excluded] == [folders[0].name] and len(cal.runs) == 5
    with pytest.raises(ParameterError, match="free"):
        calibrate_homogeneous(folders, free=("g0.bogus",))
    other = make_runs(tmp_path / "mu0", [0.1], g0=TRUE_G0, f0=TRUE_F0, epsilon=0.7, mu=0.0)
    with pytest.raises(ParameterError, match="one material"):
        calibrate_homogeneous(folders + other)
    (tmp_path / "empty").mkdir()
    r = run_cli("calibrate", str(tmp_path / "empty"))
    assert r.returncode == 2 and "summary.json" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.long
def test_bb_runs_beside_ss_runs_are_listed_not_fitted(tmp_path):
    folders = make_runs(tmp_path / "runs", I_SET[:5], g0=TRUE_G0, f0=TRUE_F0, seed=4)
    bb = ROOT / "tests" / "data" / "comparison" / "run"
    only_ss = calibrate_homogeneous(folders)
    r = run_cli("calibrate", *map(str, folders), str(bb), "--out", str(tmp_path / "cal"), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["fit"]["values"] == pytest.approx(list(only_ss.fit.values), rel=1e-9)     # BB not in the fit
    rows = {row["quantity"]: row for row in d["bb_runs"]}
    assert set(rows) == {"s/p", "delta/d"}
    assert rows["s/p"]["theory_after"] != pytest.approx(rows["s/p"]["theory_before"], rel=1e-3)
    assert "weaker data" in (tmp_path / "cal" / "calibration.md").read_text()


@pytest.mark.long
def test_default_rule_finds_an_f2_rising_towards_jamming(tmp_path):
    """Runs made with an F2Power f2: the rule frees f2.exponent, the calibrated theory is the true
    one within 2 % in s/p at every I from 0.01 to 0.5, the held-out runs are predicted within
    3 %; model.toml carries the form and the covariance."""
    truth = F2Power(1.05, 0.08)
    folders = make_runs(tmp_path / "runs", I_SET, g0=TRUE_G0, f0=TRUE_F0, f2=truth, seed=5)
    hold = [folders[2], folders[6]]
    out = tmp_path / "cal"
    cal = calibrate_homogeneous([f for f in folders if f not in hold], holdout=hold)
    cal.write(out)
    d = json.loads((out / "calibration.json").read_text())
    assert "f2.exponent" in d["fit"]["parameters"] and not d["paper_kept"]
    kept = [q for rnd in d["selection"] for t in rnd if t.get("kept") for q in t["added"]]
    assert kept == d["fit"]["parameters"][2:]
    spec = modelfile.load(out / "model.toml")
    assert isinstance(spec.f2, (F2Power, F2Cutoff)) and spec.f2.exponent > 0.04    # rising towards jamming
    true, got = (at_inertial(I_SET, m) for m in (Model(0.7, 0.53, 0.6, g0=TRUE_G0, f0=TRUE_F0, f2=truth), spec.model()))
    np.testing.assert_allclose(got["stress_ratio"], true["stress_ratio"], rtol=0.02)   # 2 s.e. of one run's s/p
    np.testing.assert_allclose(got["nu"], true["nu"], atol=0.002)
    k = len(spec.fit["parameters"])
    cov = np.array(spec.fit["covariance"])
    assert cov.shape == (k, k) and np.allclose(np.sqrt(np.diag(cov)), spec.fit["se"], rtol=1e-12)
    for row in d["distance_result"][-2:]:
        assert abs(row["stress_ratio"]["relative"]) < 0.03 and abs(row["nu"]["relative"]) < 0.03
        assert abs(row["temperature"]["relative"]) < 0.1
    md = (out / "calibration.md").read_text()
    assert "held-out error" in md and "F2Power" in md and "T fitted" in md


@pytest.mark.long
def test_default_rule_frees_f2_and_f0_together_where_neither_alone_helps():
    """The measured 1000-sphere SS set at mu = 0.1 (tests/data/ss-mu01-set, I = 0.01 to 0.5): an f2
    form alone and f0.nu_c alone each fall chi2 but raise the held-out error, so a rule that frees
    one set at a time stops at F2Power's exponent and misses I = 0.5 by 4 %; freed together they
    lower the held-out error, the rule keeps them, and the fit meets the bar (s/p and nu within
    3 % or 2 DEM standard errors) at every I."""
    cal = calibrate_homogeneous(sorted(p for p in (DATA / "ss-mu01-set").iterdir() if p.is_dir()))
    first = {tuple(t["added"]): t for t in cal.rounds[0]}
    for alone in (("f2.scale", "f2.exponent"), ("f0.nu_c",)):
        t = first[alone]
        assert t["demanded"] and t["heldout"] > t["heldout_before"], t["parameter"]
    together = first[("f2.scale", "f2.exponent", "f0.nu_c")]
    assert together["passes"] and together["heldout"] < together["heldout_before"]
    assert {"f2.scale", "f2.exponent", "f0.nu_c"} <= set(cal.fit.names)
    v = cal.verdicts()
    assert v["met"] and len(v["fitted_within_bar"]) == 7


@pytest.mark.long
def test_a_fit_that_predicts_worse_than_the_paper_is_not_returned(tmp_path):
    """Runs of the paper's own forms whose T is measured 20 % high: the g0 and f0 points move the fit
    away from the paper's forms, whose s/p and nu are the runs' own. calibrate keeps the paper's
    forms, writes them to model.toml and says so; leave-one-out stands for the missing hold-out."""
    paper = Model(0.7, 0.53, 0.587)
    folders = make_runs(tmp_path / "runs", I_SET[:6], g0=paper.g0_form, f0=paper.f0_form, noise=False)
    for f in folders:
        s = json.loads((f / "summary.json").read_text())
        s["temperature"]["mean"] *= 1.2
        (f / "summary.json").write_text(json.dumps(s))
    out = tmp_path / "cal"
    r = run_cli("calibrate", *map(str, folders), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "kept the paper's forms" in r.stdout and len([x for x in r.stdout.splitlines() if "kept" in x]) == 1
    spec = modelfile.load(out / "model.toml")
    assert (spec.g0, spec.f0, spec.f2) == (G0Paper(0.587), F0Paper(), F2Scale())
    assert spec.fit["parameters"] == [] and spec.fit["kept"] == "paper's forms"
    d = json.loads((out / "calibration.json").read_text())
    assert d["heldout_mode"] == "leave-one-out" and d["paper_kept"]
    assert d["prediction_error"]["paper"]["fitted"]["combined"] < 1e-6 < d["prediction_error"]["fit"]["fitted"]["combined"]
    assert "model.toml holds the paper's forms" in (out / "calibration.md").read_text()


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("drop", [40.0, 2000.0, 6000.0])
def test_log_chance_of_a_fall_of_chi2_beyond_scipys_range(drop, k):
    """ln P(chi2_k > drop) against the tail integral done by quadrature,
    ln Gamma(k/2, x) = -x + ln int_0^inf (x + u)^(k/2 - 1) e^-u du at x = drop/2, less ln Gamma(k/2):
    where scipy's logsf is -inf (falls above about 1500) as where it is not; and for one fall,
    fewer parameters are the more significant."""
    x, a = drop / 2, k / 2
    tail = quad(lambda u: ((x + u) / x) ** (a - 1) * math.exp(-u), 0, math.inf)[0]
    exact = -x + (a - 1) * math.log(x) + math.log(tail) - math.lgamma(a)
    assert log_chance(drop, k) == pytest.approx(exact, rel=1e-6, abs=1e-6)
    assert log_chance(drop, 1) < log_chance(drop, 2) < log_chance(drop, 3)
