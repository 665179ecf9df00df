"""Calibration: inversions by hand, and recovery of known parameters from data made with them."""

import math

import numpy as np
import pytest

from comparison.bb.calibrate_bins import Points, fit_f0, fit_g0
from theory.model import F0Paper, G0Paper, Model

E, EPS = 0.7, 0.53


def test_inversions_by_hand():
    # p = 1, nu = 0.5, T = 0.02:  g0 = p/(2(1+e) nu^2 T) = 1/(3.4 * 0.25 * 0.02) = 58.8235...
    # s = 0.4, u' = 0.5:  f2 = s/(T^1/2 u') = 0.4/(0.141421356 * 0.5) = 5.656854...
    # f0 = (a3/a1) p T/(s u'^2), a3 = 12 (1 - 0.53^2)/sqrt(pi), a1 = 3.4
    P = Points.from_state([0.5], [0.02], [1.0], [0.4], [0.5], e=E, epsilon=EPS)
    assert P.g0[0] == pytest.approx(1 / (3.4 * 0.25 * 0.02), rel=1e-14)
    assert P.f2[0] == pytest.approx(0.4 / (math.sqrt(0.02) * 0.5), rel=1e-14)
    a3 = 12 * (1 - EPS**2) / math.sqrt(math.pi)
    assert P.f0[0] == pytest.approx(a3 / 3.4 * 0.02 / (0.4 * 0.25), rel=1e-14)
    # relative errors add in quadrature with the powers of the inversion
    P = Points.from_state([0.5], [0.02], [1.0], [0.4], [0.5], e=E, epsilon=EPS,
                          se={"p": [0.03], "T": [0.0008], "nu": [0.0], "s": [0.0], "dudy": [0.01]})
    assert P.g0_se[0] / P.g0[0] == pytest.approx(math.hypot(0.03, 0.04), rel=1e-12)
    assert P.f0_se[0] / P.f0[0] == pytest.approx(math.sqrt(0.03**2 + 0.04**2 + 0.04**2), rel=1e-12)


def _homogeneous_states(g0, f0, nu, e=E, eps=EPS):
    """Steady homogeneous shear at p = 1 with the given forms: T = 1/f1, u'^3 = f3 T^(3/2)/(f0 f2),
    s = f2 T^(1/2) u' (Eqs. 2, 3 and s u' = Gamma)."""
    m = Model(e, eps, g0.nu_s, g0=g0, f0=f0)
    T = 1.0 / m.f1(nu)
    dudy = (m.f3(nu) * T**1.5 / (m.f0(nu) * m.f2(nu))) ** (1 / 3)
    s = m.f2(nu) * np.sqrt(T) * dudy
    return T, np.ones_like(nu), s, dudy


def test_fit_recovers_known_parameters():
    true_g0, true_f0 = G0Paper(nu_s=0.605), F0Paper(coeff=2.3)
    nu = np.linspace(0.50, 0.585, 18)
    T, p, s, dudy = _homogeneous_states(true_g0, true_f0, nu)
    rng = np.random.default_rng(5)
    rel = 0.02
    noisy = [a * (1 + rel * rng.standard_normal(a.shape)) for a in (T, p, s, dudy)]
    se = {"T": rel * T, "p": rel * p, "s": rel * s, "dudy": rel * dudy, "nu": 0 * nu}
    P = Points.from_state(nu, *noisy, e=E, epsilon=EPS, se=se)
    g = fit_g0(P)
    assert g.status == "converged"
    assert abs(g.values[0] - 0.605) < 3 * g.se[0] and g.se[0] < 0.005
    model = Model(E, EPS, g.form.nu_s, g0=g.form)
    f = fit_f0(P, model, names=("coeff",))
    assert abs(f.values[0] - 2.3) < 3 * f.se[0] and f.se[0] < 0.2
    # exact data: exact parameters; and two parameters at once
    P0 = Points.from_state(nu, T, p, s, dudy, e=E, epsilon=EPS, se={k: 1e-3 * v for k, v in
                                                                     (("T", T), ("p", p), ("s", s), ("dudy", dudy))})
    assert fit_g0(P0).values[0] == pytest.approx(0.605, abs=1e-7)
    f2 = fit_f0(P0, Model(E, EPS, 0.605, g0=true_g0), names=("coeff", "exponent"))
    np.testing.assert_allclose(f2.values, [2.3, 1.5], rtol=1e-5)


def test_f0_uses_only_homogeneous_points():
    g0, f0 = G0Paper(0.587), F0Paper()
    nu = np.linspace(0.5, 0.57, 6)
    T, p, s, dudy = _homogeneous_states(g0, f0, nu)
    s_bad = s.copy()
    s_bad[:3] *= 5                                   # bins where Q' matters: f0 would be off
    P = Points.from_state(nu, T, p, s_bad, dudy, e=E, epsilon=EPS,
                          se={"T": 1e-3 * T, "s": 1e-3 * s, "dudy": 1e-3 * dudy, "p": 1e-3 * p},
                          homogeneous=[False, False, False, True, True, True])
    f = fit_f0(P, Model(E, EPS, 0.587), names=("coeff",))
    assert f.values[0] == pytest.approx(26 / 15, rel=1e-5)
    from theory.kit.errors import ParameterError

    with pytest.raises(ParameterError, match="f0_params"):
        fit_f0(P, Model(E, EPS, 0.587), names=("bogus",))


def test_points_of_several_runs_concatenate():
    a = Points.from_state([0.5], [0.02], [1.0], [0.4], [0.5], e=E, epsilon=EPS, source=["a"])
    b = Points.from_state([0.55, 0.56], [0.01, 0.01], [1.0, 1.0], [0.4, 0.4], [0.5, 0.6], e=E, epsilon=EPS,
                          source=["b", "b"])
    c = a + b
    np.testing.assert_array_equal(c.nu, [0.5, 0.55, 0.56])
    np.testing.assert_array_equal(c.g0, np.concatenate([a.g0, b.g0]))
    assert c.source == ["a", "b", "b"]
