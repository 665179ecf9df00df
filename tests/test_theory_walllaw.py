"""A wall law as the boundary condition of the BVP (theory.walllaw): a condition inside the
Newton system, checked by the energy balance of the sheared layer, by the hybrid solve's
independent code path, and by finite differences of its own derivatives."""

import math

import numpy as np
import pytest

from theory import solve
from theory.collocation import residual
from theory.kit.errors import ParameterError
from theory.model import Model
from theory.problem import make_problem
from theory.walllaw import PowerLawWall, same_build

from helpers import central_differences, parameter_error

PSI = math.pi / 4
LAW = PowerLawWall(slip_coeff=3.0, dissipation_coeff=0.27)


@pytest.mark.parametrize("H", [5.0, 10.0, 20.0])
def test_the_power_in_equals_the_dissipation_in_the_bulk_and_at_the_walls(H):
    """s U = integral of Gamma over the gap + D_bottom + D_top in steady flow, with
    Gamma = f3 T^(3/2)/L = a3 phi T^2/(f0 u') from Table I and u' from the velocity profile."""
    sol = solve("BB", 1.0, H=H, psi=PSI, wall_law=LAW, tol=1e-11)
    assert sol.converged
    m = Model()
    y = np.linspace(0.0, sol.thickness, 4001)
    pr = sol.profile(y)
    nu, T = pr["nu"], pr["T"]
    du = np.gradient(pr["u"], y, edge_order=2)
    phi = nu * nu * m.g0(nu)
    gamma = m.a3 * phi * T * T / (m.f0(nu) * du)
    bulk = float(np.trapezoid(gamma, y))
    walls = sum(LAW.values(float(Tw), sol.stress_ratio)[1] for Tw in (T[0], T[-1]))
    assert sol.stress_ratio * 1.0 == pytest.approx(bulk + walls, rel=2e-5)


def test_the_solution_meets_the_law_at_its_own_wall_state():
    sol = solve("BB", 1.0, H=10.0, psi=PSI, wall_law=LAW)
    u, D, q = LAW.values(float(sol.T[0]), sol.stress_ratio)
    assert sol.slip_bottom == pytest.approx(u, rel=1e-10)
    assert sol.Q[0] == pytest.approx(q, rel=1e-8, abs=1e-12)
    u_top, _, q_top = LAW.values(float(sol.T[-1]), sol.stress_ratio)
    assert sol.slip_top == pytest.approx(u_top, rel=1e-10)
    assert -sol.Q[-1] == pytest.approx(q_top, rel=1e-8, abs=1e-12)


def test_imposing_the_laws_wall_values_reproduces_the_wall_law_solve():
    """The hybrid solve (fixed numbers, another code path) at the law's solution's own values."""
    sol = solve("BB", 1.0, H=10.0, psi=PSI, wall_law=LAW)
    hyb = solve("BB", 1.0, H=10.0, psi=PSI, wall_slip=(sol.slip_bottom, sol.slip_top),
                wall_flux=(float(sol.Q[0]), -float(sol.Q[-1])))
    assert hyb.stress_ratio == pytest.approx(sol.stress_ratio, rel=1e-8)
    assert hyb.thickness == pytest.approx(sol.thickness, rel=1e-8)


def test_the_collocation_jacobian_with_a_wall_law_matches_finite_differences():
    m = Model()
    problem = make_problem("BB", 1.0, m, PSI, 10.0, wall_law=PowerLawWall(2.0, 0.3, 1.2, 0.7))
    sol = solve("BB", 1.0, H=10.0, psi=PSI, wall_law=problem.bottom.law)
    N = 16
    xi = np.cos(np.pi * np.arange(N + 1) / N)[::-1]
    y = (xi + 1) / 2 * sol.thickness
    pr = sol.profile(y)
    z = np.concatenate([np.log(m.nu_s - pr["nu"]), pr["Q"], [sol.stress_ratio * 1.01, sol.thickness * 0.99]])
    R, J = residual(problem, z, N)
    fd = central_differences(lambda x: residual(problem, x, N, jacobian=False)[0], z, 1e-7)
    rows = slice(2 * N, 2 * N + 3)  # the boundary rows and the velocity condition carry the law
    np.testing.assert_allclose(J[rows], fd[rows], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(J, fd, rtol=1e-4, atol=1e-6)


def test_a_more_dissipative_wall_raises_the_stress_ratio():
    lo = solve("BB", 1.0, H=10.0, psi=PSI, wall_law=PowerLawWall(3.0, 0.1))
    hi = solve("BB", 1.0, H=10.0, psi=PSI, wall_law=PowerLawWall(3.0, 0.5))
    assert hi.stress_ratio > lo.stress_ratio
    assert hi.T[0] < lo.T[0]


def test_the_solution_says_which_conditions_held():
    sol = solve("BB", 1.0, H=10.0, psi=PSI, wall_law=LAW)
    assert sol.boundary_conditions["bottom"]["slip"] == "wall law PowerLawWall"
    assert sol.boundary_conditions["top"]["energy_flux"] == "wall law PowerLawWall"
    plain = solve("BB", 1.0, H=10.0, psi=PSI)
    assert plain.boundary_conditions["bottom"]["energy_flux"] == "Eq. 12"


@pytest.mark.parametrize("kw, name", [({"slip_coeff": -1.0, "dissipation_coeff": 0.1}, "slip_coeff"),
                                      ({"slip_coeff": 1.0, "dissipation_coeff": math.nan}, "dissipation_coeff"),
                                      ({"slip_coeff": 1.0, "dissipation_coeff": 0.1, "slip_exponent": 9.0},
                                       "slip_exponent")])
def test_bad_law_parameters_name_the_parameter(kw, name):
    assert parameter_error(PowerLawWall, **kw).name == name


def test_a_law_and_imposed_values_together_are_refused():
    with pytest.raises(ParameterError, match="not both"):
        solve("BB", 1.0, H=10.0, psi=PSI, wall_law=LAW, wall_slip=0.01)


def test_wall_builds_differ_by_any_of_their_keys():
    a = {"wall_layout": "random", "psi": PSI, "psi_convention": "density", "mu_wall": 0.5, "mu": 0.5}
    assert same_build(a, dict(a))
    for k, v in (("wall_layout", "regular"), ("psi", PSI + 1e-3), ("mu_wall", 0.0), ("mu", 0.0),
                 ("psi_convention", "spacing")):
        assert not same_build(a, a | {k: v})


def test_continuation_along_h_keeps_the_wall_law():
    from theory.solver import continuation

    sols = continuation("BB", "H", [8.0, 12.0], U=1.0, psi=PSI, wall_law=LAW)
    for H, sol in zip((8.0, 12.0), sols):
        one = solve("BB", 1.0, H=H, psi=PSI, wall_law=LAW)
        assert sol.stress_ratio == pytest.approx(one.stress_ratio, rel=1e-8)
        assert sol.boundary_conditions["top"]["slip"] == "wall law PowerLawWall"


def _model_file(tmp_path, build):
    from theory.modelfile import dumps, mapping
    from theory.model import F0Paper, G0Paper

    walls = LAW.to_mapping() | {"build": build, "fit": {"chi2": 1.0}}
    path = tmp_path / "model.toml"
    path.write_text(dumps(mapping(0.7, 0.53, G0Paper(0.587), F0Paper(), walls=walls)))
    return path


def test_a_model_files_wall_law_holds_for_its_build_only(tmp_path):
    from theory.modelfile import load
    from theory.kit.scene import Scene

    scene = Scene.load("inputs/validate-bb-small.toml")
    build = {"wall_layout": "random", "psi": PSI, "psi_convention": "density", "mu_wall": 0.5, "mu": 0.5}
    spec = load(_model_file(tmp_path, build))
    assert spec.walls == LAW
    kw = spec.solve_kwargs(scene)
    assert kw["wall_law"] == LAW
    assert "wall law" in spec.walls_note(scene)
    other = load(_model_file(tmp_path, build | {"wall_layout": "regular"}))
    assert "wall_law" not in other.solve_kwargs(scene)
    assert other.walls_note(scene).startswith("Eqs. 11-12")


@pytest.mark.parametrize("change, key", [({"slip_coeff": -2.0}, "walls.slip_coeff"),
                                         ({"form": "Nope"}, "walls.form"),
                                         ({"build": {"psi": PSI}}, "[walls.build]")])
def test_a_bad_walls_section_is_refused_naming_the_key(tmp_path, change, key):
    from theory.modelfile import from_mapping, mapping
    from theory.model import F0Paper, G0Paper

    walls = LAW.to_mapping() | {"build": {"wall_layout": "random", "psi": PSI, "psi_convention": "density"}}
    data = mapping(0.7, 0.53, G0Paper(0.587), F0Paper(), walls=walls | change)
    assert parameter_error(from_mapping, data, "m.toml").name == key


def test_sweep_with_a_model_file_solves_every_point_with_its_wall_law(tmp_path, shearband_json):
    build = {"wall_layout": "random", "psi": PSI, "psi_convention": "density", "mu_wall": 0.5, "mu": 0.5}
    model = _model_file(tmp_path, build)
    rows = shearband_json("sweep", "inputs/validate-bb-small.toml", "--along", "H", "--min", "8", "--max", "12",
                          "--n", "3", "--model", model, "--json")
    assert [r["boundary_conditions"]["bottom"]["slip"] for r in rows] == ["wall law PowerLawWall"] * 3
    one = solve("BB", 1.0, H=12.0, psi=PSI, wall_law=LAW)
    assert rows[-1]["stress_ratio"] == pytest.approx(one.stress_ratio, rel=1e-8)
    rows = shearband_json("sweep", "inputs/validate-bb-small.toml", "--min", "0.5", "--max", "2", "--n", "6",
                          "--model", model, "--json")
    assert all(r["boundary_conditions"]["top"]["energy_flux"] == "wall law PowerLawWall" for r in rows)
