"""Piecewise collocation across the kink of the blended g0 at nu = 0.4."""

import math

import numpy as np
import pytest

from theory import chebyshev as cheb
from theory import reference, solve, sweep
from theory.model import Model


@pytest.fixture(scope="module")
def dilute():
    return solve("BB", 30.0, H=10.0)


def test_the_blend_case_converges_on_pieces_split_where_nu_crosses_the_kink(dilute):
    sol = dilute
    assert sol.converged, sol.message
    assert sol.nu.min() < 0.4 < sol.nu.max()
    assert sol.pieces == 3 and len(sol.breaks) == 2  # nu < 0.4 near each wall
    np.testing.assert_allclose(sol.profile(np.array(sol.breaks))["nu"], 0.4, rtol=0, atol=1e-12)
    assert max(sol.piece_tails) <= 1e-10 and sol.resolution <= 1e-10
    # the hold-up is the imposed H, summed over the pieces
    assert 6 / math.pi * sol.integral(sol.nu) == pytest.approx(10.0, rel=1e-12)
    # the symmetric problem gives symmetric interfaces
    assert sol.breaks[0] == pytest.approx(sol.thickness - sol.breaks[1], rel=1e-9)


def test_each_piece_converges_spectrally(dilute):
    """On each piece the Chebyshev coefficients of nu fall geometrically (a straight line in
    log |c_k| against k), where one series over the whole gap decays only algebraically."""
    sol = dilute
    n = sol.nodes // sol.pieces
    for k, nu in enumerate(sol.nu.reshape(sol.pieces, n)):
        c = np.abs(cheb.coefficients(nu))
        kk = np.arange(2, n // 2)
        # the odd coefficients of the symmetric middle piece are at roundoff (one may be exactly
        # 0): floored at roundoff of the leading one
        slope = np.polyfit(kk, np.log(np.maximum(c[kk], 1e-15 * c[0])), 1)[0]
        assert slope < -0.5, (k, slope)  # each further coefficient at least e^0.5 smaller
    # the same profile as one series over the whole gap, on 161 nodes (five times as many as a
    # piece): its tail is still far above the pieces' (algebraic decay across the kink)
    c1 = np.abs(cheb.coefficients(to_nu_of(sol, 160)))
    assert c1[-3:].max() / np.mean(sol.nu) > 1e-9 > 10 * max(sol.piece_tails)


def to_nu_of(sol, N):
    """The piecewise solution's nu sampled on one Chebyshev grid of N intervals."""
    return sol.profile(sol.thickness * cheb.grid(N)[0])["nu"]


def test_the_blend_case_agrees_with_solve_bvp_in_the_log_variable(dilute):
    sol = dilute
    xi, y, p = reference.to_log_guess(reference.guess_from(sol, n_mesh=81), Model())
    s, d, res = reference.solve_log("BB", 30.0, Model(), psi=math.pi / 4, H=10.0,
                                    guess=(xi, y, (p[0] * 1.03, p[1] * 0.97)), tol=1e-6)
    assert res.status == 0, res.message
    assert abs(s / sol.stress_ratio - 1) < 1e-8 and abs(d / sol.thickness - 1) < 1e-8
    nu_bvp = Model().nu_s * -np.expm1(res.sol(np.linspace(0, 1, 21))[0])
    np.testing.assert_allclose(sol.profile(np.linspace(0, 1, 21) * sol.thickness)["nu"], nu_bvp, rtol=1e-6)


def test_a_finer_piecewise_solve_moves_nothing(dilute):
    fine = solve("BB", 30.0, H=10.0, tol=1e-12, nodes=int(1.5 * dilute.nodes), guess=dilute)
    assert fine.converged and fine.pieces == 3 and fine.nodes > dilute.nodes
    assert fine.stress_ratio == pytest.approx(dilute.stress_ratio, rel=1e-10)
    assert fine.thickness == pytest.approx(dilute.thickness, rel=1e-10)


def test_velocity_is_continuous_and_balances_U(dilute):
    sol = dilute
    assert sol.u[0] == pytest.approx(sol.slip_bottom, abs=1e-12)
    assert sol.u[-1] == pytest.approx(30.0 - sol.slip_top, rel=1e-9)
    n = sol.nodes // sol.pieces
    u = sol.u.reshape(sol.pieces, n)
    np.testing.assert_allclose(u[:-1, -1], u[1:, 0], rtol=1e-14)
    # s = f2 T^1/2 u' holds on every piece
    m = Model()
    np.testing.assert_allclose(m.f2(sol.nu) * np.sqrt(sol.T) * sol.derivative(sol.u), sol.stress_ratio, rtol=1e-8)


def test_one_crossing_gives_two_pieces():
    """Asymmetric walls (a hybrid solve with no energy flux through the top wall): nu crosses
    0.4 only near the bottom wall, so the gap is split once."""
    ref = solve("BB", 30.0)
    sol = solve("BB", 30.0, wall_flux=(float(ref.Q[0]), 0.0))
    assert sol.converged, sol.message
    assert sol.pieces == 2 and sol.nu[0] < 0.4 < sol.nu[-1]
    assert max(sol.piece_tails) <= 1e-10
    assert sol.Q[-1] == pytest.approx(0.0, abs=1e-12) and sol.Q[0] == pytest.approx(ref.Q[0], rel=1e-12)
    fine = solve("BB", 30.0, wall_flux=(float(ref.Q[0]), 0.0), tol=1e-12, nodes=int(1.5 * sol.nodes), guess=sol)
    assert fine.converged and fine.stress_ratio == pytest.approx(sol.stress_ratio, rel=1e-10)


def test_a_sweep_across_the_onset_of_the_split_matches_single_solves():
    """Along U the profile starts to cross nu = 0.4 (one interval below, three pieces above)."""
    U = list(np.geomspace(12.0, 30.0, 7))
    sols = sweep("BB", U)
    assert sols[0].pieces == 1 and sols[-1].pieces == 3
    for u, s in zip(U, sols):
        ref = solve("BB", u)
        assert s.converged and ref.converged and s.pieces == ref.pieces
        assert s.stress_ratio == pytest.approx(ref.stress_ratio, rel=1e-8)
        assert s.thickness == pytest.approx(ref.thickness, rel=1e-8)
