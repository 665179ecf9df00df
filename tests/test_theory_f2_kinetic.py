"""The F2Kinetic form (F2Power times 1 + kinetic/(nu g0)): its ratio against the formula written
out by hand, its derivative against finite differences, a BB solve against the independent
solve_bvp formulation with f2 written out by hand, the model file, and the fit's choice of it."""

from __future__ import annotations

import numpy as np
import pytest

from theory.f2forms import F2Kinetic, F2Power
from theory.kit.errors import ParameterError
from theory.model import Model

from helpers import assert_bb_solve_matches_reference

E, EPS, NUS = 0.7, 0.53, 0.587
KIN = F2Kinetic(scale=0.8, exponent=0.1, kinetic=2.0)


def g0_hand(nu, nu_s=NUS):
    """Vescovi et al.'s g0 written out (Carnahan-Starling below 0.4)."""
    gcs = (2 - nu) / (2 * (1 - nu) ** 3)
    if nu <= 0.4:
        return gcs
    f = (nu**2 - 0.8 * nu + nu_s * (0.8 - nu_s)) / (0.8 * nu_s - 0.16 - nu_s**2)
    return f * gcs + (1 - f) * 2 / (nu_s - nu)


def r_hand(form, nu):
    return form.scale * (1 - nu / NUS) ** -form.exponent * (1 + form.kinetic / (nu * g0_hand(nu)))


class HandF2:
    """A model whose f2 is Table I's times r_hand: what the reference formulation reads."""

    def __init__(self, form):
        self.base, self.form = Model(E, EPS, NUS), form

    def __getattr__(self, name):
        return getattr(self.base, name)

    def f2(self, nu):
        nu = np.asarray(nu, dtype=float)
        return self.base.f2(nu) * np.vectorize(lambda v: r_hand(self.form, v))(nu)


@pytest.mark.parametrize("nu", [0.3, 0.45, 0.51, 0.56, 0.585])
def test_ratio_and_derivative(nu):
    m = Model(E, EPS, NUS, f2=KIN)
    r, dr = m.f2_form.ratio(nu, None, m)
    assert r == pytest.approx(r_hand(KIN, nu), rel=1e-13)
    h = 1e-6
    fd = (-r_hand(KIN, nu + 2 * h) + 8 * r_hand(KIN, nu + h) - 8 * r_hand(KIN, nu - h) + r_hand(KIN, nu - 2 * h)) / (12 * h)
    assert dr == pytest.approx(fd, rel=1e-6)
    # arrays, and x = nu_s - nu given exactly, give the same
    ra, dra = m.f2_form.ratio(np.array([nu, nu]), np.array([NUS - nu] * 2), m)
    assert ra == pytest.approx([r, r], rel=1e-13) and dra == pytest.approx([dr, dr], rel=1e-12)


def test_kinetic_zero_is_the_power_form_and_ranges_are_checked():
    m0 = Model(E, EPS, NUS, f2=F2Kinetic(0.9, 0.2, 0.0))
    mp = Model(E, EPS, NUS, f2=F2Power(0.9, 0.2))
    nu = np.linspace(0.45, 0.58, 7)
    assert m0.f2_form.ratio(nu, None, m0)[0] == pytest.approx(mp.f2_form.ratio(nu, None, mp)[0], rel=1e-15)
    assert F2Kinetic(1.2).constant == 1.2 and KIN.constant is None
    with pytest.raises(ParameterError, match="kinetic"):
        F2Kinetic(1.0, 0.1, -0.5)


def test_bb_solve_agrees_with_the_reference_formulation():
    assert_bb_solve_matches_reference(Model(E, EPS, NUS, f2=KIN), HandF2(KIN))


def test_the_model_file_reads_it_back(tmp_path):
    from theory import modelfile

    text = (f"format = 1\n[material]\ne = {E}\nepsilon = {EPS}\n[g0]\nform = \"G0Paper\"\nnu_s = {NUS}\n"
            "[f0]\nform = \"F0Paper\"\ncoeff = 1.7333\nnu_0 = 0.49\nnu_c = 0.64\nexponent = 1.5\n[f2]\nform = \"F2Kinetic\"\nscale = 0.8\nexponent = 0.1\nkinetic = 2.0\n")
    (tmp_path / "model.toml").write_text(text)
    spec = modelfile.load(tmp_path / "model.toml")
    assert spec.f2 == KIN
    (tmp_path / "bad.toml").write_text(text.replace("kinetic = 2.0", "kinetic = -1.0"))
    with pytest.raises(ParameterError, match="kinetic"):
        modelfile.load(tmp_path / "bad.toml")
