"""The compiled path (numba) against the numpy path and against an independent solve_bvp
transcription: the same residuals, Jacobians, Newton iterations, checks and gauges to
roundoff, and sweeps that agree to the tolerance; skipped where numba is not installed."""

import math

import numpy as np
import pytest

from theory import compiled, reference, sweep
from theory.collocation import _check_batch, _nodes_needed, _resolution_batch, cold_guess, residual
from theory.model import Model
from theory.newton import _lu_solve, _newton_batch, newton
from theory.paper import CURVES
from theory.problem import make_problem

needs_numba = pytest.mark.skipif(not compiled.available(),
                                 reason="numba is not installed (the optional extra: pip install -e '.[fast]') "
                                        "or SHEARBAND_COMPILED=0")
PROBLEMS = [("EE", {}), ("BE", {"psi": math.pi / 4}), ("BB", {"psi": math.pi / 4, "H": 10})]


@pytest.fixture
def numpy_path(monkeypatch):
    """A function that runs its argument on the numpy path."""
    def run(f, *args, **kw):
        with monkeypatch.context() as m:
            m.setattr(compiled, "ENABLED", False)
            return f(*args, **kw)
    return run


def _close(a, b, rel):
    a, b = np.asarray(a), np.asarray(b)
    return np.allclose(a, b, rtol=rel, atol=rel * np.abs(b).max())


@needs_numba
@pytest.mark.parametrize("case,kw", PROBLEMS)
def test_residual_and_jacobian_agree(case, kw, numpy_path):
    rng = np.random.default_rng(1)
    p = make_problem(case, 1.3, Model(), **kw)
    N = 18
    assert compiled.setup(p) is not None
    z = cold_guess(p, N)
    Z = z + 0.05 * rng.standard_normal((5, z.size)) * np.abs(z)
    U = np.linspace(0.5, 2.0, 5)
    for jac in (True, False):
        R, J = residual(p, Z, N, jacobian=jac, U=U)
        R0, J0 = numpy_path(residual, p, Z, N, jacobian=jac, U=U)
        assert _close(R, R0, 1e-12)
        if jac:
            assert _close(J, J0, 1e-12)
    r, j = residual(p, Z[0], N)
    r0, j0 = numpy_path(residual, p, Z[0], N)
    assert _close(r, r0, 1e-12) and _close(j, j0, 1e-12)


@needs_numba
@pytest.mark.parametrize("case,kw", PROBLEMS)
def test_newton_iterations_agree(case, kw, numpy_path):
    """The damped Newton iteration from a cold start and the stacked one from perturbed
    solutions: the same steps, so the same status, iteration counts and states."""
    p = make_problem(case, 1.0, Model(), **kw)
    N = 16
    z0 = cold_guess(p, N)
    z, status, it, lu = newton(p, z0, N, 1e-10)
    z_, status_, it_, lu_ = numpy_path(newton, p, z0, N, 1e-10)
    assert status == status_ == "converged" and it == it_ and it > 3
    assert _close(z, z_, 1e-10)
    b = np.linspace(1.0, 2.0, z.size)  # the factors (pivots may differ at ties) solve alike
    assert _close(_lu_solve(lu, b), _lu_solve(lu_, b), 1e-8)
    U = np.array([0.98, 1.0, 1.03])
    Z = z + 1e-5 * np.outer([1.0, -2.0, 3.0], np.abs(z))
    got = _newton_batch(p, Z, U, N, 1e-10)
    want = numpy_path(_newton_batch, p, Z, U, N, 1e-10)
    assert got[1].all() and (got[1] == want[1]).all() and (got[2] == want[2]).all()
    assert _close(got[0], want[0], 1e-12) and _close(got[3], want[3], 1e-8)


@needs_numba
@pytest.mark.parametrize("case,kw", PROBLEMS)
def test_checks_and_gauges_agree(case, kw, numpy_path):
    p = make_problem(case, 1.0, Model(), **kw)
    N = 20
    z = newton(p, cold_guess(p, N), N, 1e-10)[0]
    Z = z + 1e-3 * np.outer([0.0, 1.0, -1.0], np.sin(np.arange(z.size)))
    U = np.array([1.0, 1.1, 0.9])
    for f in (_check_batch, _resolution_batch):
        got, want = f(p, Z, N, U), numpy_path(f, p, Z, N, U)
        for a, b in zip(got if isinstance(got, tuple) else [got], want if isinstance(want, tuple) else [want]):
            assert _close(a, b, 1e-10)
    assert _nodes_needed(p, Z[1], N, 1e-12) == numpy_path(_nodes_needed, p, Z[1], N, 1e-12) > N


@needs_numba
@pytest.mark.parametrize("label", ["EE", "BE psi=pi/4 mu=0.5", "BB H=10", "BB H=50"])
def test_sweeps_agree(label, numpy_path):
    """The compiled sweep (one point after another) and the numpy one (in waves) reach the
    same solutions to well within the tolerance asked."""
    case, kw = CURVES[label]
    Us = np.linspace(0.1, 3.0, 30)
    fast = sweep(case, Us, tol=1e-11, **kw)
    slow = numpy_path(sweep, case, Us, tol=1e-11, **kw)
    assert sum(a.converged for a in fast) >= 29
    for a, b in zip(fast, slow):
        assert a.converged == b.converged
        if a.converged:
            assert a.residual <= 1e-8
            assert a.stress_ratio == pytest.approx(b.stress_ratio, rel=1e-11)
            assert a.thickness == pytest.approx(b.thickness, rel=1e-11)


@needs_numba
@pytest.mark.parametrize("label", ["EE", "BE psi=pi/4 mu=0.5", "BB H=10"])
def test_sweep_agrees_with_solve_bvp(label):
    """The compiled sweep at the benchmark's tolerance against scipy's solve_bvp on a second
    transcription of the equations (theory.reference), started off the answer, at both ends
    and in the middle of the curve."""
    case, kw = CURVES[label]
    Us = np.linspace(0.1, 3.0, 30)
    sols = sweep(case, Us, tol=1e-7, **kw)
    m = Model()
    for i in (1, 14, 29):
        sol = sols[i]
        xi, y, (s0, d0) = reference.guess_from(sol)
        s, delta, res = reference.solve_log(case, Us[i], m, psi=kw.get("psi", math.pi / 4), H=kw.get("H"),
                                            guess=reference.to_log_guess((xi, y, (1.02 * s0, 0.98 * d0)), m),
                                            tol=1e-10)
        assert res.status == 0, res.message
        assert sol.stress_ratio == pytest.approx(s, rel=1e-8)
        assert sol.thickness == pytest.approx(delta, rel=1e-8)


def test_other_forms_take_the_numpy_path():
    from theory.model import G0Paper

    class MyG0(G0Paper):
        pass

    p = make_problem("EE", 1.0, Model(g0=MyG0()))
    assert compiled.setup(p) is None
    p = make_problem("BB", 1.0, Model(), psi=math.pi / 4, H=10, wall_slip=0.1)
    assert compiled.setup(p) is None
