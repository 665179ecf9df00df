"""Homogeneous shear at a given inertial number: the inversion of I(nu), checked by hand."""

import math

import numpy as np
import pytest

from theory.kit.errors import ParameterError, SolverError
from theory.model import F0Paper, G0Paper, Model, J_of
from theory.simple_shear import at_inertial

E, EPS, NUS = 0.7, 0.53, 0.587


def _table_I(nu, e=E, eps=EPS, nu_s=NUS, coeff=26 / 15):
    """f0, f1, f2, f3 at nu written out from Table I and the errata (independent of theory.model)."""
    gcs = (2 - nu) / (2 * (1 - nu) ** 3)
    f = (nu**2 - 0.8 * nu + nu_s * (0.8 - nu_s)) / (0.8 * nu_s - 0.16 - nu_s**2)
    g0 = f * gcs + (1 - f) * 2 / (nu_s - nu)
    G = nu * g0
    J = (1 + e) / 2 + (math.pi / 4) * (3 * e - 1) * (1 + e) ** 2 / (24 - (1 - e) * (11 - e))
    f1 = 2 * (1 + e) * nu * G
    f2 = 8 * J / (5 * math.sqrt(math.pi)) * nu * G
    f3 = 12 * (1 - eps**2) / math.sqrt(math.pi) * nu * G
    f0 = math.sqrt(f2 / f3) * (coeff * (1 - eps) * (nu - 0.49) / (0.64 - nu) + 1) ** 1.5
    return f0, f1, f2, f3


@pytest.mark.parametrize("nu", [0.50, 0.55, 0.58, 0.586])
def test_state_at_the_inertial_number_of_a_hand_computed_state(nu):
    # at p = rho = d = 1: T = 1/f1, and s u' = Gamma with s = f2 T^1/2 u', Gamma = f3 T^3/2 / L,
    # L = f0 u'/T^1/2  gives  u'^3 = f3 T^(3/2)/(f0 f2)
    f0, f1, f2, f3 = _table_I(nu)
    T = 1 / f1
    rate = (f3 * T**1.5 / (f0 * f2)) ** (1 / 3)
    s = f2 * math.sqrt(T) * rate
    st = at_inertial([rate], Model(E, EPS, NUS))
    assert st["nu"][0] == pytest.approx(nu, abs=1e-11)
    assert st["stress_ratio"][0] == pytest.approx(s, rel=1e-9)
    assert st["temperature"][0] == pytest.approx(T, rel=1e-8)
    # the energy balance holds in the returned state
    L = f0 * rate / math.sqrt(T)
    assert st["stress_ratio"][0] * rate == pytest.approx(f3 * T**1.5 / L, rel=1e-8)


def test_yield_limit_as_I_goes_to_zero():
    # errata: s/p -> (f2/f1)(f3/(f0 f2))^(1/3) at nu_s, with g0 cancelling
    J = J_of(E)
    a1, a2, a3 = 2 * (1 + E), 8 * J / (5 * math.sqrt(math.pi)), 12 * (1 - EPS**2) / math.sqrt(math.pi)
    f0_s = math.sqrt(a2 / a3) * (26 / 15 * (1 - EPS) * (NUS - 0.49) / (0.64 - NUS) + 1) ** 1.5
    limit = (a2 / a1) * (a3 / (f0_s * a2)) ** (1 / 3)
    st = at_inertial([1e-3, 1e-5, 1e-7], Model(E, EPS, NUS))
    assert np.all(np.diff(st["stress_ratio"]) < 0)          # falls towards the yield ratio
    assert st["stress_ratio"][-1] == pytest.approx(limit, rel=1e-6)
    assert NUS - st["nu"][-1] < 1e-10
    assert np.all(np.diff(st["nu"]) > 0)


def test_a_larger_f0_coefficient_dilates_and_lowers_s_over_p():
    base = at_inertial([0.1], Model(E, EPS, NUS))
    more = at_inertial([0.1], Model(E, EPS, NUS, f0=F0Paper(coeff=3.0)))
    assert more["stress_ratio"][0] < base["stress_ratio"][0]
    # g0 leaves s/p(nu) alone but moves nu(I): a later divergence packs denser at the same I
    later = at_inertial([0.1], Model(E, EPS, 0.6, g0=G0Paper(0.6)))
    assert later["nu"][0] > base["nu"][0]


def test_bad_inertial_numbers():
    with pytest.raises(ParameterError, match="I"):
        at_inertial([0.0])
    with pytest.raises(ParameterError, match="I"):
        at_inertial([float("nan")])
    with pytest.raises(SolverError, match="outside the range"):
        at_inertial([1e6])
