"""Pluggable g0 and f0, sweeps over the full velocity range, simple shear and the BB -> BE
transition of Fig. 6."""

import math

import numpy as np
import pytest

from theory import chebyshev as cheb
from theory import solve, sweep
from theory.model import F0Paper, G0Paper, Model
from theory.simple_shear import rheology, yield_stress_ratio
from theory.transition import transition


def test_a_g0_form_is_the_same_as_the_parameter_it_carries():
    a = solve("BB", 1.0, nu_s=0.6)
    b = solve("BB", 1.0, g0=G0Paper(0.6))
    assert b.stress_ratio == pytest.approx(a.stress_ratio, rel=1e-13)
    assert b.params["nu_s"] == 0.6


def test_plain_callables_replace_g0_and_f0():
    """A user's g0(nu) and f0(nu), differentiated numerically, reproduce the analytic forms."""
    m = Model()
    g = G0Paper(0.587)
    sol_c = solve("BE", 1.5, g0=lambda nu: g(nu), nu_s=0.587, f0=lambda nu: m.f0_form(nu, m))
    sol_a = solve("BE", 1.5)
    assert sol_c.converged
    assert sol_c.stress_ratio == pytest.approx(sol_a.stress_ratio, rel=1e-6)
    assert sol_c.thickness == pytest.approx(sol_a.thickness, rel=1e-6)


def test_f0_coefficients_move_the_solution_the_way_the_physics_says():
    """A larger f0 means a longer correlation length and less dissipation: a lower s/p."""
    base = solve("BB", 1.0).stress_ratio
    assert solve("BB", 1.0, f0=F0Paper(coeff=2.5)).stress_ratio < base
    assert solve("BB", 1.0, f0=F0Paper(coeff=1.0)).stress_ratio > base


@pytest.mark.parametrize("case", ["EE", "BE", "BB"])
def test_sweeps_cover_001_to_10(case):
    U = np.geomspace(0.01, 10, 13)
    sols = sweep(case, U)
    for u, s in zip(U, sols):
        if case == "BE" and u <= s.limit["U_min"]:
            assert s.status == "no_solution"
        else:
            assert s.converged, (u, s.message)
    ok = [s for s in sols if s.converged]
    assert all(b.thickness >= a.thickness for a, b in zip(ok, ok[1:]))  # gap grows with U


def test_simple_shear_rheology_is_monotone_and_ends_at_the_yield_ratio():
    r = rheology(100)
    assert np.all(np.diff(r["stress_ratio"]) < 0)  # denser -> lower s/p
    assert np.all(np.diff(r["inertial_parameter"]) < 0)
    assert r["inertial_parameter"][-1] == 0.0
    assert r["stress_ratio"][-1] == pytest.approx(yield_stress_ratio(), rel=1e-12)
    # paper: mu = 0.1 has a lower yield ratio than mu = 0.5
    assert yield_stress_ratio(epsilon=0.59, nu_s=0.613) < yield_stress_ratio()


def test_transition_branches_satisfy_their_defining_conditions():
    t = transition(10.0, U_values=np.geomspace(0.1, 6, 30))
    assert t.U_ri < t.U_split < t.U_fill
    m = Model()
    # the BB centre is at the bed fraction at U_split
    bb = solve("BB", t.U_split, H=10.0)
    assert float(cheb.interpolate(bb.nu, [0.5])[0]) == pytest.approx(m.nu_bed, rel=1e-9)
    # two BE bands (each at U/2) hold all H at U_fill: no bed left
    be = solve("BE", t.U_fill / 2)
    band = 6 / math.pi * be.thickness * float(cheb.grid(be.nodes - 1)[2] @ be.nu)
    assert 2 * band == pytest.approx(10.0, rel=1e-8)
    # bands of one diameter at U_ri, and the plateau is their stress ratio
    ri = solve("BE", t.U_ri / 2)
    assert ri.thickness == pytest.approx(1.0, rel=1e-8)
    assert t.plateau == pytest.approx(ri.stress_ratio, rel=1e-10)
    U, r, regime = t.composite()
    assert set(regime) == {0, 1, 2}
    assert np.nanmin(r) < t.plateau and np.nanmin(r) < r[-1]  # a minimum, as in Fig. 6
