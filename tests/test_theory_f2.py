"""The f2 forms: f2 = r(nu) a2 phi.  Limits that reduce one form to another, exact derivatives
against finite differences (the forms, the ODE functions, the boundary terms, the collocation
Jacobian), simple shear against the hand formula, and a BB solve against the independent
solve_bvp formulation with f2 written out by hand."""

import math

import numpy as np
import pytest

from theory import collocation, reference, solve
from theory import solver as S
from theory.f2forms import F2Cutoff, F2Power, F2Scale
from theory.kit.errors import ParameterError
from theory.model import F0Paper, J_of, Model
from theory.simple_shear import at_inertial

from helpers import assert_bb_solve_matches_reference, assert_interior_matches_reference, central_differences

E, EPS, NUS = 0.7, 0.53, 0.587
POWER = F2Power(scale=1.15, exponent=0.12)
CUTOFF = F2Cutoff(scale=1.1, exponent=0.3, cutoff=0.005)


@pytest.fixture(params=[POWER, CUTOFF], ids=["power", "cutoff"])
def form(request):
    """Each f2 form with an exponent: the power form and the one with a cutoff."""
    return request.param


def richardson(f, x, h=1e-6):
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


def r_hand(form, nu, nu_s=NUS):
    """The ratio of each form written out from its definition."""
    if isinstance(form, F2Scale):
        return form.scale
    if isinstance(form, F2Power):
        return form.scale * (1 - nu / nu_s) ** -form.exponent
    return form.scale * ((nu_s - nu + form.cutoff) / (nu_s + form.cutoff)) ** -form.exponent


class HandF2:
    """Model with f2 replaced by Table I's times r_hand: what the reference formulation reads."""

    def __init__(self, form):
        self.base = Model(E, EPS, NUS)                     # Table I's f2 (f0's prefactor is Table I's either way)
        self.form = form

    def __getattr__(self, name):
        return getattr(self.base, name)

    def f2(self, nu):
        return self.base.f2(nu) * r_hand(self.form, np.asarray(nu, dtype=float))


def _table_I(nu):
    gcs = (2 - nu) / (2 * (1 - nu) ** 3)
    f = (nu**2 - 0.8 * nu + NUS * (0.8 - NUS)) / (0.8 * NUS - 0.16 - NUS**2)
    G = nu * (f * gcs + (1 - f) * 2 / (NUS - nu))
    J = J_of(E)
    f1 = 2 * (1 + E) * nu * G
    f2 = 8 * J / (5 * math.sqrt(math.pi)) * nu * G
    f3 = 12 * (1 - EPS**2) / math.sqrt(math.pi) * nu * G
    f0 = math.sqrt(f2 / f3) * (26 / 15 * (1 - EPS) * (nu - 0.49) / (0.64 - nu) + 1) ** 1.5
    return f0, f1, f2, f3


# ---------------------------------------------------------------------- the forms
def test_forms_reduce_to_one_another():
    nu = np.linspace(0.45, 0.586, 9)
    m = Model()
    for form in (F2Power(1.3, 0.0), F2Cutoff(1.3, 0.0, 0.02)):
        r, r1 = form.ratio(nu, None, m)
        np.testing.assert_array_equal(r, 1.3)
        np.testing.assert_array_equal(r1, 0.0)
    # a vanishing cutoff is the power form
    near = F2Cutoff(1.3, 0.2, 1e-12).ratio(nu, None, m)[0]
    np.testing.assert_allclose(near, F2Power(1.3, 0.2).ratio(nu, None, m)[0], rtol=1e-9)
    # Model(f2_scale=c) is Model(f2=F2Scale(c)); Table I's f2 is scale 1
    assert Model(f2_scale=1.2).f2_form == F2Scale(1.2) and Model().f2_form == F2Scale(1.0)
    np.testing.assert_allclose(Model(f2=F2Scale(1.2)).f2(nu), 1.2 * m.f2(nu), rtol=1e-15)
    a, b = Model(f2=F2Power(1.2, 0.0)).interior(nu), Model(f2_scale=1.2).interior(nu)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-14)


def test_ratio_and_its_derivative_by_hand(form):
    m = Model(E, EPS, NUS, f2=form)
    for nu in (0.5, 0.57, 0.586):
        r, r1 = m.f2_ratio(np.array([nu]))
        assert r[0] == pytest.approx(r_hand(form, nu), rel=1e-14)
        assert r1[0] == pytest.approx(richardson(lambda v: r_hand(form, v), nu, 1e-7), rel=1e-7)
        # x given exactly: the same ratio
        assert m.f2_ratio(np.array([nu]), np.array([NUS - nu]))[0][0] == pytest.approx(r[0], rel=1e-13)


def test_interior_and_boundary_derivatives_match_finite_differences(form):
    m = Model(E, EPS, NUS, f2=form)
    for nu in (0.52, 0.57, 0.585):
        vals = m.interior(np.array([nu]))
        for k in (0, 2, 4):
            fd = richardson(lambda x: m.interior(np.array([x]))[k][0], nu)
            assert vals[k + 1][0] == pytest.approx(fd, rel=1e-6)
    nu, s, psi = 0.575, 0.43, math.pi / 5
    _, dq_nu, dq_s = m.erodible_flux(nu, s)
    assert dq_nu == pytest.approx(richardson(lambda x: m.erodible_flux(x, s)[0], nu), rel=1e-7)
    assert dq_s == pytest.approx(richardson(lambda x: m.erodible_flux(nu, x)[0], s), rel=1e-7)
    (_, qb_nu, qb_s), _ = m.bumpy_flux(nu, s, psi)
    assert qb_nu == pytest.approx(richardson(lambda x: m.bumpy_flux(x, s, psi)[0][0], nu), rel=1e-6)
    assert qb_s == pytest.approx(richardson(lambda x: m.bumpy_flux(nu, x, psi)[0][0], s), rel=1e-7)
    # an array of boundary values (a batch) gives the same as one float
    (qa, qa_nu, _), _ = m.bumpy_flux(np.array([nu, nu]), s, psi)
    assert qa[1] == pytest.approx(m.bumpy_flux(nu, s, psi)[0][0], rel=1e-14)
    assert qa_nu[0] == pytest.approx(qb_nu, rel=1e-13)


def test_functions_and_boundary_terms_match_the_printed_equations_with_f2_by_hand(form):
    m, hand = Model(E, EPS, NUS, f2=form), HandF2(form)
    assert_interior_matches_reference(m, hand)
    s = 0.42
    for x in (0.55, 0.581):
        assert m.erodible_flux(x, s)[0] == pytest.approx(reference.Q_E(hand, x, s), rel=1e-13)
        assert m.bumpy_flux(x, s, math.pi / 4)[0][0] == pytest.approx(reference.Q_B(hand, x, s, math.pi / 4),
                                                                     rel=1e-11)


def test_collocation_jacobian_matches_finite_differences_with_a_power_f2():
    N = 10
    for case in ("BB", "BE"):
        problem = S.make_problem(case, 1.5, Model(E, EPS, NUS, f2=POWER), math.pi / 4, 10.0)
        z = collocation.cold_guess(problem, N)
        z = z + 1e-3 * np.sin(np.arange(z.size))          # off the uniform state: every entry matters
        R, Jm = collocation.residual(problem, z, N)
        fd = central_differences(lambda x: collocation.residual(problem, x, N, jacobian=False)[0], z, 1e-6)
        np.testing.assert_allclose(Jm, fd, rtol=1e-5, atol=1e-7 * np.abs(Jm).max())


# ---------------------------------------------------------------------- simple shear
def test_simple_shear_against_the_hand_formula(form):
    m = Model(E, EPS, NUS, f2=form)
    for nu in (0.5, 0.56, 0.585):
        f0, f1, f2, f3 = _table_I(nu)
        f2 *= r_hand(form, nu)
        ratio, inertial = m.simple_shear(np.array([nu]))
        assert ratio[0] == pytest.approx((f2 / f1) * (f3 / (f0 * f2)) ** (1 / 3), rel=1e-12)
        assert inertial[0] == pytest.approx((f3 / (f0 * f2)) ** (1 / 3) / math.sqrt(f1), rel=1e-12)
        st = at_inertial([inertial[0]], m)                 # and back from I
        assert st["nu"][0] == pytest.approx(nu, abs=1e-11)
        assert st["stress_ratio"][0] == pytest.approx(ratio[0], rel=1e-9)


def test_yield_stress_ratio_of_each_form():
    f0_s = Model().f0(NUS)
    a1, a2, a3 = 2 * (1 + E), 8 * J_of(E) / (5 * math.sqrt(math.pi)), 12 * (1 - EPS**2) / math.sqrt(math.pi)
    for form, r in ((F2Scale(1.2), 1.2), (CUTOFF, CUTOFF.scale * (1 + NUS / CUTOFF.cutoff) ** CUTOFF.exponent)):
        want = (a2 * r / a1) * (a3 / (a2 * r * f0_s)) ** (1 / 3)
        assert Model(f2=form).yield_stress_ratio() == pytest.approx(want, rel=1e-12)
    assert Model(f2=POWER).yield_stress_ratio() == math.inf
    # and s/p of F2Power grows without bound as I falls
    st = at_inertial([1e-2, 1e-4, 1e-6], Model(f2=POWER))
    assert np.all(np.diff(st["stress_ratio"]) > 0)


# ---------------------------------------------------------------------- the solver
def test_bb_solve_with_a_power_f2_agrees_with_the_reference_formulation():
    m = Model(E, EPS, NUS, f2=POWER)
    sol = solve("BB", 1.0, model=m)
    assert sol.converged, sol.message
    assert sol.params["f2"] == repr(POWER)
    plain = solve("BB", 1.0)
    assert sol.stress_ratio > plain.stress_ratio * 1.05      # a larger f2: a larger s/p
    assert_bb_solve_matches_reference(m, HandF2(POWER))


def test_scale_form_solves_as_the_scaled_model_and_exponent_zero_is_the_scale():
    a = solve("BE", 1.0, model=Model(f2=F2Scale(1.2)))
    b = solve("BE", 1.0, model=Model(f2=F2Power(1.2, 0.0)))
    assert a.converged and b.converged
    assert a.stress_ratio == pytest.approx(b.stress_ratio, rel=1e-12)
    assert a.params["f2_scale"] == 1.2
    xi, y, p = reference.guess_from(a)
    s, delta, res = reference.solve_reference("BE", 1.0, HandF2(F2Scale(1.2)), psi=math.pi / 4,
                                              guess=(xi, y, (p[0] * 1.02, p[1] * 0.98)), tol=1e-9)
    assert res.status == 0 and s == pytest.approx(a.stress_ratio, rel=1e-8)


def test_bad_f2_forms_are_refused():
    for bad in (lambda: F2Scale(0.0), lambda: F2Power(1.0, -0.1), lambda: F2Power(1.0, math.nan),
                lambda: F2Cutoff(1.0, 0.2, 0.0), lambda: F2Power(-1.0, 0.1)):
        with pytest.raises(ParameterError):
            bad()
    with pytest.raises(ParameterError, match="not both"):
        Model(f2=POWER, f2_scale=1.2)
    with pytest.raises(ParameterError, match="f2"):
        Model(f2=1.2)
    for bad in (dict(coeff=0.0), dict(exponent=-1.0), dict(nu_0=0.65), dict(nu_c=1.2)):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            F0Paper(**bad)
