"""Table I, the boundary terms and the errata: each checked against a limit or a second form."""

import math

import numpy as np
import pytest

from theory import reference
from theory.kit.errors import ParameterError
from theory.model import F0Paper, G0Paper, J_of, M_of, Model

from helpers import assert_interior_matches_reference


def J_printed(e):
    return (1 + e) / 2 + (math.pi / 4) * (3 * e - 1) * (1 + e) ** 2 / (2 * (1 - e) * (11 - e))


def richardson(f, x, h=1e-4):
    """Fourth-order central difference, independent of the analytic derivatives."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


# ---------------------------------------------------------------------- errata limits
def test_J_elastic_limit_is_dense_enskog_viscosity_factor():
    assert J_of(1.0) == pytest.approx(1 + math.pi / 12, rel=1e-15)


def test_printed_J_diverges_where_corrected_J_does_not():
    assert J_printed(1 - 1e-9) > 1e7
    assert J_of(1 - 1e-9) == pytest.approx(1 + math.pi / 12, rel=1e-8)


def test_M_elastic_limit_and_equivalent_form():
    assert M_of(1.0) == pytest.approx(1 + 9 * math.pi / 32, rel=1e-15)
    for e in (0.1, 0.5, 0.7, 0.95):
        assert M_of(e) == pytest.approx((1 + e) / 2 + (9 * math.pi / 8) * (2 * e - 1) * (1 + e) ** 2 / (9 + 7 * e),
                                        rel=1e-14)


def test_g0_blend_is_carnahan_starling_below_04_and_diverges_at_nu_s():
    g = G0Paper(0.587)
    for nu in (0.1, 0.3, 0.4):
        assert g(nu) == pytest.approx((2 - nu) / (2 * (1 - nu) ** 3), rel=1e-14)
    # continuous, with a continuous slope, at 0.4
    assert g(0.4 + 1e-9) == pytest.approx(g(0.4), rel=1e-7)
    assert g.derivatives(0.4 + 1e-9)[1] == pytest.approx(g.derivatives(0.4 - 1e-9)[1], rel=1e-6)
    # the 2/(nu_s - nu) singularity dominates at nu_s
    x = 1e-8
    assert g(0.587 - x) * x / 2 == pytest.approx(1.0, rel=1e-6)


def test_g0_derivatives_match_finite_differences():
    g = G0Paper(0.6)
    for nu in (0.2, 0.45, 0.55, 0.59):
        v, d1, d2 = g.derivatives(nu)
        assert d1 == pytest.approx(richardson(g, nu, 1e-5), rel=1e-7)
        assert d2 == pytest.approx(richardson(lambda x: g.derivatives(x)[1], nu, 1e-5), rel=1e-7)
        # the scalar fast path and the array path agree
        arr = g.derivatives(np.array([nu]))
        assert [float(a[0]) for a in arr] == pytest.approx([v, d1, d2], rel=1e-14)


def test_g0_rearranged_singular_part_matches_the_printed_blend():
    """g0 = f g_CS + (1 - f) 2/(nu_s - nu) written out as printed (errata), against the code's
    rearrangement without cancellation, over the dense branch and within 1e-9 of nu_s."""
    nus = 0.587
    g = G0Paper(nus)
    D = (nus - 0.4) ** 2
    for nu in (0.41, 0.5, 0.58, nus - 1e-6, nus - 1e-9):
        x = nus - nu
        f = (nu ** 2 - 0.8 * nu + nus * (0.8 - nus)) / (0.8 * nus - 0.16 - nus ** 2)
        printed = f * (2 - nu) / (2 * (1 - nu) ** 3) + (1 - f) * 2 / x
        assert f == pytest.approx(x * (nu + nus - 0.8) / D, rel=1e-6)
        assert g.derivatives(np.array([nu]), x=np.array([x]))[0][0] == pytest.approx(printed, rel=1e-9)


def test_scalar_points_agree_with_the_array_forms():
    """The boundary conditions' float-only paths against the array paths (whose derivatives are
    checked against finite differences above)."""
    m = Model()
    g, f = m.g0_form, m.f0_form
    for nu in (0.1, 0.4, 0.45, 0.55, 0.58, 0.587 - 1e-7):
        assert g.point(nu) == pytest.approx([a[0] for a in g.derivatives(np.array([nu]))[:2]], rel=1e-13)
        assert f.point(nu, m) == pytest.approx([a[0] for a in f.derivatives(np.array([nu]), m)], rel=1e-13)


def test_f0_derivative_and_divergence_at_064():
    m = Model()
    f = m.f0_form
    for nu in (0.5, 0.58):
        assert f.derivatives(nu, m)[1] == pytest.approx(richardson(lambda x: f(x, m), nu, 1e-5), rel=1e-7)
    assert f(0.64 - 1e-9, m) > 1e10
    # (f2/f3)^(1/2) prefactor, independent of g0
    assert f(0.49, m) == pytest.approx(math.sqrt(m.f2(0.55) / m.f3(0.55)), rel=1e-14)


def test_interior_functions_match_the_printed_equations():
    m = Model()
    assert_interior_matches_reference(m, m)


def test_interior_derivatives_match_finite_differences():
    m = Model()
    for nu in (0.52, 0.57, 0.585):
        vals = m.interior(np.array([nu]))
        for k in (0, 2, 4):
            fd = richardson(lambda x: m.interior(np.array([x]))[k][0], nu, 1e-6)
            assert vals[k + 1][0] == pytest.approx(fd, rel=1e-6)


# ---------------------------------------------------------------------- boundary terms
@pytest.mark.parametrize("psi", [math.pi / 4, math.pi / 6, math.pi / 2, 0.3])
def test_boundary_terms_match_the_printed_equations(psi):
    m = Model()
    for nu in (0.55, 0.581):
        s = 0.41
        assert m.erodible_flux(nu, s)[0] == pytest.approx(reference.Q_E(m, nu, s), rel=1e-13)
        (qb, _, _), (ub, _, _) = m.bumpy_flux(nu, s, psi)
        assert ub == pytest.approx(reference.u_B(m, nu, s, psi), rel=1e-12)
        assert qb == pytest.approx(reference.Q_B(m, nu, s, psi), rel=1e-11)


def test_boundary_derivatives_match_finite_differences():
    m = Model()
    nu, s, psi = 0.575, 0.43, math.pi / 5
    q, dq_nu, dq_s = m.erodible_flux(nu, s)
    assert dq_nu == pytest.approx(richardson(lambda x: m.erodible_flux(x, s)[0], nu, 1e-6), rel=1e-7)
    assert dq_s == pytest.approx(richardson(lambda x: m.erodible_flux(nu, x)[0], s, 1e-6), rel=1e-7)
    (qb, qb_nu, qb_s), (ub, ub_nu, ub_s) = m.bumpy_flux(nu, s, psi)
    assert qb_nu == pytest.approx(richardson(lambda x: m.bumpy_flux(x, s, psi)[0][0], nu, 1e-6), rel=1e-6)
    assert qb_s == pytest.approx(richardson(lambda x: m.bumpy_flux(nu, x, psi)[0][0], s, 1e-6), rel=1e-7)
    assert ub_nu == pytest.approx(richardson(lambda x: m.bumpy_slip(x, s, psi)[0], nu, 1e-6), rel=1e-6)


def test_corrected_slip_bracket_identity_and_flat_wall_divergence():
    for psi in (0.01, 0.3, math.pi / 4, 1.2):
        printed_corrected = (2 / 3) * (2 / math.sin(psi) ** 2 * (1 - math.cos(psi)) - math.cos(psi))
        factored = (2 / 3) * (1 - math.cos(psi)) * (2 + math.cos(psi)) / (1 + math.cos(psi))
        assert factored == pytest.approx(printed_corrected, rel=1e-9)
    m = Model()
    # a flat wall (psi -> 0) cannot grip the flow: the slip diverges like 1/psi^2
    u1 = m.bumpy_slip(0.57, 0.4, 1e-2)[0]
    u2 = m.bumpy_slip(0.57, 0.4, 1e-3)[0]
    assert u2 / u1 == pytest.approx(100.0, rel=1e-3)
    # and the small-psi form has no cancellation: same value at psi = 1e-6 as the series
    D = m.bumpy_constants(1e-6)[0]
    assert D == pytest.approx((2 / 3) * (1e-12 / 2) * 3 / 2, rel=1e-9)


# ---------------------------------------------------------------------- simple shear
def test_yield_ratio_closed_form_and_g0_cancels():
    m = Model()
    expected = (m.f2(0.5) / m.f1(0.5)) * (m.f3(0.5) / (m.f0(m.nu_s) * m.f2(0.5))) ** (1 / 3)
    assert m.yield_stress_ratio() == pytest.approx(expected, rel=1e-14)
    # another g0 with the same nu_s leaves s/p of simple shear unchanged
    other = Model(g0=G0Paper(0.587), f0=F0Paper())
    nu = np.linspace(0.5, 0.58, 5)
    np.testing.assert_allclose(other.simple_shear(nu)[0], m.simple_shear(nu)[0], rtol=1e-15)
    # simple shear: production equals dissipation
    ratio, rate = m.simple_shear(nu)
    T = 1 / m.f1(nu)
    L = m.f0(nu) * rate / np.sqrt(T)
    np.testing.assert_allclose(ratio * rate, m.f3(nu) * T**1.5 / L, rtol=1e-12)
    np.testing.assert_allclose(ratio, m.f2(nu) * np.sqrt(T) * rate, rtol=1e-12)


def test_bad_model_parameters_are_rejected():
    with pytest.raises(ParameterError, match="nu_s"):
        G0Paper(0.7)
    with pytest.raises(ParameterError, match="e:"):
        Model(e=1.2)
    with pytest.raises(ParameterError, match="epsilon"):
        Model(epsilon=0.0)
