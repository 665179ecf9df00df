"""The boundary-value problems: physics limits, conservation, symmetry, convergence, a second
solver, and every status the solver can return."""

import math

import numpy as np
import pytest

from theory import chebyshev as cheb
from theory import compiled, reference, solve, sweep
from theory import newton as newton_module
from theory import solver as S
from theory.kit.errors import ParameterError
from theory.model import Model

CASES = [("EE", 1.0, {}), ("BE", 1.0, {}), ("BB", 1.0, {}), ("BB", 3.0, {"H": 5.0}), ("BE", 2.0, {"psi": math.pi / 6})]


@pytest.fixture(scope="module")
def solutions():
    return {(c, U, tuple(kw.items())): solve(c, U, **kw) for c, U, kw in CASES}


def _get(solutions, c, U, kw):
    return solutions[(c, U, tuple(kw.items()))]


@pytest.mark.parametrize("case,U,kw", CASES)
def test_converged_solution_satisfies_the_printed_equations(solutions, case, U, kw):
    """Recompute the balances from the returned profiles with the paper's own formulas."""
    sol = _get(solutions, case, U, kw)
    assert sol.converged, sol.message
    m = Model()
    D = cheb.grid(sol.nodes - 1)[1] / sol.thickness  # d/dy on the solution's nodes
    T = m.temperature(sol.nu)
    # pressure p = rho f1 T = 1 everywhere and shear stress s = rho d f2 T^1/2 u' uniform (= s)
    np.testing.assert_allclose(m.f1(sol.nu) * sol.T, 1.0, rtol=1e-13)
    s_local = m.f2(sol.nu) * np.sqrt(T) * (D @ sol.u)
    np.testing.assert_allclose(s_local, sol.stress_ratio, rtol=1e-8)
    # energy: Q(delta) - Q(0) = int (s u' - Gamma) dy, with Gamma from Eqs. (4) and (6)
    du = D @ sol.u
    gamma = m.f3(sol.nu) * T**1.5 / (m.f0(sol.nu) * du / np.sqrt(T))
    W = cheb.grid(sol.nodes - 1)[2] * sol.thickness
    assert sol.Q[-1] - sol.Q[0] == pytest.approx(W @ (sol.stress_ratio * du - gamma), rel=1e-8, abs=1e-12)
    # Fourier's law of Eq. (5): Q = -f4 T^1/2 T'
    np.testing.assert_allclose(-m.f4(sol.nu) * np.sqrt(T) * (D @ T), sol.Q, rtol=1e-6, atol=1e-9 * abs(sol.Q).max())
    # boundary conditions, with the formulas as printed (errata applied)
    psi = kw.get("psi", math.pi / 4)
    s = sol.stress_ratio
    assert sol.u[0] == pytest.approx(0.0 if case != "BB" else reference.u_B(m, sol.nu[0], s, psi), abs=1e-12)
    top_slip = 0.0 if case == "EE" else reference.u_B(m, sol.nu[-1], s, psi)
    assert sol.u[-1] == pytest.approx(U - top_slip, rel=1e-9)
    if case in ("EE", "BE"):
        assert sol.nu[0] == pytest.approx(0.99 * 0.587, rel=1e-13)
        assert sol.Q[0] == pytest.approx(reference.Q_E(m, sol.nu[0], s), rel=1e-9)
    if case == "EE":
        assert sol.Q[-1] == pytest.approx(-reference.Q_E(m, sol.nu[-1], s), rel=1e-9)
    if case in ("BE", "BB"):
        assert sol.Q[-1] == pytest.approx(-reference.Q_B(m, sol.nu[-1], s, psi), rel=1e-9)
    if case == "BB":
        assert sol.Q[0] == pytest.approx(reference.Q_B(m, sol.nu[0], s, psi), rel=1e-9)
        assert 6 / math.pi * (W @ sol.nu) == pytest.approx(kw.get("H", 10.0), rel=1e-12)


@pytest.mark.parametrize("case,U,kw", CASES[:4])
def test_agrees_with_plain_solve_bvp_transcription(solutions, case, U, kw):
    """A second formulation (u and the hold-up as ODEs, bvp4c-like collocation, FD Jacobian)."""
    sol = _get(solutions, case, U, kw)
    xi, y, p = reference.guess_from(sol)
    p = (p[0] * 1.03, p[1] * 0.97)  # start it off the answer
    s, delta, res = reference.solve_reference(case, U, Model(), psi=math.pi / 4, H=kw.get("H", 10.0),
                                             guess=(xi, y * np.array([[1.0], [1.0], [0.9]] + ([[1.0]] if case == "BB" else [])), p),
                                             tol=1e-9)
    assert res.status == 0, res.message
    assert s == pytest.approx(sol.stress_ratio, rel=1e-8)
    assert delta == pytest.approx(sol.thickness, rel=1e-8)


@pytest.mark.parametrize("case,U,kw", [c for c in CASES if c[0] in ("EE", "BB")])
def test_symmetric_problems_have_symmetric_profiles(solutions, case, U, kw):
    sol = _get(solutions, case, U, kw)
    xi = np.linspace(0, 1, 11)
    a = sol.profile(xi * sol.thickness)
    b = sol.profile((1 - xi) * sol.thickness)
    np.testing.assert_allclose(a["nu"], b["nu"], rtol=1e-10)
    np.testing.assert_allclose(a["Q"], -b["Q"], atol=1e-9 * np.abs(sol.Q).max())
    np.testing.assert_allclose(a["u"] + b["u"], U, rtol=1e-10)
    assert sol.slip_bottom == pytest.approx(sol.slip_top, rel=1e-9)


def test_homogeneous_shear_as_a_bvp_reproduces_the_simple_shear_relation():
    """Adiabatic, no-slip walls neither feed nor drain energy: the flow must be simple shear."""
    m = Model()
    for U, H in ((0.5, 10.0), (3.0, 20.0)):
        prob = S.Problem(m, S.Boundary("adiabatic"), S.Boundary("adiabatic"), U, H)
        sol = S.solve_problem(prob)
        assert sol.converged, sol.message
        nu = float(np.mean(sol.nu))
        np.testing.assert_allclose(sol.nu, nu, rtol=1e-11)
        ratio, rate = m.simple_shear(nu)
        assert sol.stress_ratio == pytest.approx(float(ratio), rel=1e-10)
        assert U / sol.thickness == pytest.approx(float(rate), rel=1e-10)
        assert sol.thickness == pytest.approx(math.pi * H / (6 * nu), rel=1e-12)


def test_spectral_convergence_under_mesh_refinement():
    """Errors in s/p and delta fall geometrically with N (log error linear in N)."""
    ref = solve("BB", 3.0, tol=1e-13, nodes=96, max_nodes=96)
    Ns = np.array([8, 10, 12, 14, 16, 18])
    err = []
    for N in Ns:
        s = solve("BB", 3.0, tol=1e-13, nodes=int(N), max_nodes=int(N), guess=ref)
        assert s.status in ("converged", "resolution", "residual")
        err.append(abs(s.stress_ratio / ref.stress_ratio - 1))
    slope, _ = np.polyfit(Ns, np.log(err), 1)
    assert slope < -0.8  # at least a factor e^0.8 = 2.2 per added node
    assert err[-1] < 1e-10 and err[0] > 1e-6


def test_tolerance_controls_the_error():
    ref = solve("EE", 3.0, tol=1e-13)
    for tol in (1e-6, 1e-8, 1e-10):
        s = solve("EE", 3.0, tol=tol)
        assert s.converged
        assert abs(s.stress_ratio / ref.stress_ratio - 1) < 10 * tol
        assert abs(s.thickness / ref.thickness - 1) < 10 * tol


def test_sweep_matches_independent_solves_in_any_order():
    U = [3.0, 0.2, 1.0, 0.5]
    sols = sweep("BB", U)
    for u, s in zip(U, sols):
        assert s.U == u and s.converged
        assert s.stress_ratio == pytest.approx(solve("BB", u).stress_ratio, rel=1e-9)


@pytest.mark.parametrize("case", ["EE", "BE", "BB"])
def test_batched_sweep_matches_independent_solves(case):
    """The batched sweep (the default) against a cold solve at each U and against the
    point-by-point sweep, with the points given in any order."""
    U = list(np.geomspace(0.15, 4.0, 14))[::-1]  # any order
    sols = sweep(case, U)
    single = sweep(case, U, batch=False)
    for u, s, p in zip(U, sols, single):
        ref = solve(case, u)
        assert s.U == u and s.converged and ref.converged and p.converged
        assert s.stress_ratio == pytest.approx(ref.stress_ratio, rel=1e-8)
        assert s.thickness == pytest.approx(ref.thickness, rel=1e-8)
        assert s.stress_ratio == pytest.approx(p.stress_ratio, rel=1e-8)
        assert s.residual <= 1e-7
        assert s.limit == p.limit and s.boundary_conditions == p.boundary_conditions


def test_batched_sweep_falls_back_point_by_point(monkeypatch):
    """With every stacked step refused, each point is solved by continuation from its nearest
    anchor, with the same answers; U = 0 and a BE band below U_min keep their statuses."""
    monkeypatch.setattr(newton_module, "BATCH_FULL_STEP", 0.0)
    lim = S.be_collapse_limit(Model(), math.pi / 4)
    U = [0.0, 0.5 * lim["U_min"], 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0]
    sols = sweep("BE", U)
    assert [s.status for s in sols[:2]] == ["no_solution", "no_solution"]
    for u, s in zip(U[2:], sols[2:]):
        assert s.converged
        assert s.stress_ratio == pytest.approx(solve("BE", u).stress_ratio, rel=1e-8)


def test_continuation_in_H_psi_and_e():
    for name, values in (("H", [10, 12, 15]), ("psi", [math.pi / 4, 0.7, 0.6]), ("e", [0.7, 0.75, 0.8])):
        sols = S.continuation("BB", name, values, U=1.0)
        for v, s in zip(values, sols):
            assert s.converged
            assert s.stress_ratio == pytest.approx(solve("BB", 1.0, **{name: v}).stress_ratio, rel=1e-9)


# ---------------------------------------------------------------------- no solution and limits
def test_be_band_collapses_at_the_analytic_minimum_velocity():
    m = Model()
    lim = S.be_collapse_limit(m, math.pi / 4)
    # the limit itself: Q_B + Q_E = 0 at the bed and U_min = u_B there
    assert reference.Q_B(m, m.nu_bed, lim["stress_ratio"], math.pi / 4) == pytest.approx(
        -reference.Q_E(m, m.nu_bed, lim["stress_ratio"]), rel=1e-10)
    below = solve("BE", 0.99 * lim["U_min"])
    assert below.status == "no_solution" and "U_min" in below.message
    just_above = sweep("BE", [1.0, 0.3, 0.15, lim["U_min"] * 1.01, lim["U_min"] * 1.001])[-1]
    assert just_above.converged
    assert just_above.thickness < 0.01
    assert just_above.stress_ratio == pytest.approx(lim["stress_ratio"], rel=1e-2)


def test_zero_velocity_has_no_solution():
    for case in ("EE", "BE", "BB"):
        s = solve(case, 0.0)
        assert s.status == "no_solution" and not s.converged


# ---------------------------------------------------------------------- every failure status
def test_status_max_iterations():
    prob = S.make_problem("BB", 9.5, Model(), math.pi / 4, 10.0)
    sol = S.solve_problem(prob, max_iter=1)
    assert sol.status == "max_iterations" and not sol.converged


def test_status_out_of_domain():
    # an f0 that is negative has no real dissipation length: the first residual is not finite
    sol = solve("EE", 1.0, f0=lambda nu: -1.0 + 0 * nu)
    assert sol.status == "out_of_domain"


def test_status_resolution():
    sol = solve("BB", 9.5, nodes=6, max_nodes=6)
    assert sol.status == "resolution" and sol.resolution > 1e-10


def test_status_singular(monkeypatch):
    real = S.residual

    def singular(problem, z, N, jacobian=True):
        R, Jm = real(problem, z, N, jacobian)
        return R, (None if Jm is None else np.zeros_like(Jm))

    monkeypatch.setattr(newton_module, "residual", singular)
    monkeypatch.setattr(compiled, "ENABLED", False)  # the numpy path, which calls that residual
    sol = S.solve_problem(S.make_problem("EE", 1.0, Model()))
    assert sol.status == "singular"


def test_status_residual(monkeypatch):
    monkeypatch.setattr(newton_module, "RESIDUAL_FACTOR", 0.0)
    monkeypatch.setattr(newton_module, "RESIDUAL_FLOOR", 1e-30)
    sol = S.solve_problem(S.make_problem("EE", 1.0, Model()))
    assert sol.status == "residual" and sol.residual > 1e-30 and not sol.converged


def test_every_status_has_a_message():
    assert set(S.TERMINATION_MESSAGES) == {"converged", "max_iterations", "singular", "out_of_domain",
                                           "resolution", "residual", "no_solution"}


def test_profile_of_a_failed_solution_is_an_error():
    with pytest.raises(ValueError, match="status"):
        solve("BE", 0.01).profile([0.0])


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw,name", [
    (dict(case="BB", U=1, nu_s=0.4), "nu_s"), (dict(case="BB", U=1, nu_s=0.64), "nu_s"),
    (dict(case="BB", U=1, e=0.0), "e"), (dict(case="BB", U=1, e=1.01), "e"),
    (dict(case="BB", U=1, epsilon=0.0), "epsilon"), (dict(case="BB", U=1, epsilon=1.5), "epsilon"),
    (dict(case="BB", U=1, psi=0.0), "psi"), (dict(case="BB", U=1, psi=1.6), "psi"),
    (dict(case="BB", U=1, H=0.0), "H"), (dict(case="BB", U=1, H=-1), "H"),
    (dict(case="BB", U=-0.1), "U"), (dict(case="XY", U=1), "case"),
    (dict(case="EE", U=1, psi=0.5), "psi"), (dict(case="EE", U=1, H=5), "H"), (dict(case="BE", U=1, H=5), "H"),
    (dict(case="BB", U=float("nan")), "U"), (dict(case="BB", U=1, tol=0.5), "tol"),
])
def test_bad_input_names_the_parameter(kw, name):
    with pytest.raises(ParameterError) as info:
        solve(kw.pop("case"), kw.pop("U"), **kw)
    assert info.value.name == name
    assert "\n" not in str(info.value)


def test_solution_is_built_once():
    """A Solution is frozen: its fields are given when it is built, and a changed copy is a new
    object (its lazily computed profiles still work)."""
    import dataclasses

    s = solve("BB", 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.solve_time = 0.0
    t = dataclasses.replace(s, solve_time=0.0)
    assert t.solve_time == 0.0 and s.solve_time > 0.0
    assert np.allclose(t.u, s.u) and np.allclose(t.T, s.T)
