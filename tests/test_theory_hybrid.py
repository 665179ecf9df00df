"""The hybrid solve: measured wall slip and energy flux imposed in place of Eqs. 11-12."""

import numpy as np
import pytest

from theory import solve
from theory.kit.errors import ParameterError

CASES = [("BB", 1.0, {"H": 10.0}), ("BB", 3.0, {"H": 5.0}), ("BE", 1.0, {}), ("BE", 0.6, {})]


def _own_walls(case, sol):
    """The theory's own slip and flux into the flow at the bumpy wall(s), as (slip, flux)."""
    if case == "BB":
        return (sol.slip_bottom, sol.slip_top), (float(sol.Q[0]), float(-sol.Q[-1]))
    return sol.slip_top, float(-sol.Q[-1])


@pytest.mark.parametrize("case,U,kw", CASES)
@pytest.mark.parametrize("which", ["both", "slip", "flux"])
def test_imposing_the_theorys_own_walls_reproduces_the_ordinary_solve(case, U, kw, which):
    ref = solve(case, U, **kw)
    assert ref.converged
    slip, flux = _own_walls(case, ref)
    walls = {"both": dict(wall_slip=slip, wall_flux=flux), "slip": dict(wall_slip=slip),
             "flux": dict(wall_flux=flux)}[which]
    hyb = solve(case, U, **kw, **walls)
    assert hyb.converged, hyb.message
    assert abs(hyb.stress_ratio / ref.stress_ratio - 1) < 1e-8
    assert abs(hyb.thickness / ref.thickness - 1) < 1e-8
    y = np.linspace(0.0, ref.thickness, 41)
    p_ref, p_hyb = ref.profile(y), hyb.profile(np.minimum(y, hyb.thickness))
    for key in ("nu", "u", "T", "Q"):  # to 1e-8 of each profile's largest value (u and Q cross 0)
        np.testing.assert_allclose(p_hyb[key], p_ref[key], rtol=0, atol=1e-8 * np.abs(p_ref[key]).max(),
                                   err_msg=key)
    top = hyb.boundary_conditions["top"]
    assert top["slip"].startswith("imposed") == (which != "flux")
    assert top["energy_flux"].startswith("imposed") == (which != "slip")
    assert ref.boundary_conditions["top"] == {"kind": "bumpy", "slip": "Eq. 11", "energy_flux": "Eq. 12"}


def test_the_imposed_values_are_the_solutions_boundary_values():
    hyb = solve("BB", 1.0, wall_slip=(0.05, 0.2), wall_flux=(0.02, 0.04))
    assert hyb.converged
    assert hyb.slip_bottom == 0.05 and hyb.slip_top == 0.2
    assert abs(hyb.u[0] - 0.05) < 1e-12 and abs(1.0 - hyb.u[-1] - 0.2) < 1e-9
    # the sign convention: Q(0) = q_bottom, Q(delta) = -q_top (fluxes into the flow)
    assert abs(hyb.Q[0] - 0.02) < 1e-12 and abs(hyb.Q[-1] + 0.04) < 1e-12
    assert hyb.params["wall_slip"] == [0.05, 0.2] and hyb.params["wall_flux"] == [0.02, 0.04]
    assert hyb.boundary_conditions["bottom"]["kind"] == "bumpy"


@pytest.mark.parametrize("case,kw", [("BB", {"H": 10.0}), ("BE", {})])
def test_a_larger_wall_source_heats_the_layer_and_lowers_the_stress_ratio(case, kw):
    ref = solve(case, 1.0, **kw)
    slip, flux = _own_walls(case, ref)
    more = solve(case, 1.0, wall_slip=slip, wall_flux=np.multiply(flux, 1.5), **kw)
    less = solve(case, 1.0, wall_slip=slip, wall_flux=np.multiply(flux, 0.5), **kw)
    assert more.converged and less.converged
    assert less.T.mean() < ref.T.mean() < more.T.mean()
    assert less.nu.mean() > ref.nu.mean() > more.nu.mean()
    assert less.stress_ratio > ref.stress_ratio > more.stress_ratio


def test_a_wall_sink_cools_the_layer_below_the_adiabatic_walls():
    adiabatic = solve("BB", 1.0, wall_flux=0.0)
    sink = solve("BB", 1.0, wall_flux=-0.005)
    assert adiabatic.converged and sink.converged
    assert abs(adiabatic.Q[0]) < 1e-14 and sink.T.mean() < adiabatic.T.mean()
    # a sink at the walls: the temperature falls towards them, as in the DEM
    assert sink.T[0] < sink.T[len(sink.T) // 2]


def test_imposed_slip_not_below_U_has_no_solution():
    sol = solve("BB", 1.0, wall_slip=0.5)
    assert sol.status == "no_solution" and "slip" in sol.message


@pytest.mark.parametrize("case,kw,name", [
    ("EE", dict(wall_slip=0.1), "wall_slip"), ("EE", dict(wall_flux=0.1), "wall_flux"),
    ("BE", dict(wall_slip=(0.1, 0.2)), "wall_slip"), ("BB", dict(wall_slip=(0.1, 0.2, 0.3)), "wall_slip"),
    ("BB", dict(wall_slip=-0.1), "wall_slip"), ("BB", dict(wall_flux=float("inf")), "wall_flux"),
    ("BB", dict(wall_flux="a lot"), "wall_flux"),
])
def test_bad_wall_values_name_the_parameter(case, kw, name):
    with pytest.raises(ParameterError) as info:
        solve(case, 1.0, **kw)
    assert info.value.name == name and "\n" not in str(info.value)


def test_cli_hybrid_solve_reports_the_imposed_conditions(shearband_json):
    out = shearband_json("solve", "--case", "BB", "--U", "1", "--wall-slip", "0.1", "0.12", "--wall-flux", "0.03",
                         "--json")
    assert out["slip_bottom"] == 0.1 and out["slip_top"] == 0.12
    assert out["wall_flux"] == [0.03, 0.03]
    assert out["boundary_conditions"]["bottom"]["energy_flux"] == "imposed 0.03"


@pytest.mark.parametrize("args", [["--wall-slip", "-1"], ["--wall-slip", "1", "2", "3"], ["--wall-flux", "x"]])
def test_cli_bad_wall_values_are_one_line_errors(args, shearband):
    r = shearband("solve", "--case", "BB", "--U", "1", *args)
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.strip().splitlines()) == 1
