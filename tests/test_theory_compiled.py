"""The compiled path (numba) against the numpy path: the same residuals, Jacobians and sweeps
to roundoff; skipped where numba is not installed."""

import math

import numpy as np
import pytest

from theory import compiled, sweep
from theory.collocation import cold_guess, residual
from theory.model import Model
from theory.paper import CURVES
from theory.problem import make_problem

needs_numba = pytest.mark.skipif(compiled.kernels() is None,
                                 reason="numba is not installed (the optional extra: pip install -e '.[fast]')")


@pytest.fixture
def numpy_path(monkeypatch):
    """A function that runs its argument on the numpy path."""
    def run(f, *args, **kw):
        with monkeypatch.context() as m:
            m.setattr(compiled, "ENABLED", False)
            return f(*args, **kw)
    return run


@needs_numba
@pytest.mark.parametrize("case,kw", [("EE", {}), ("BE", {"psi": math.pi / 4}), ("BB", {"psi": math.pi / 4, "H": 10})])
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
        assert np.allclose(R, R0, rtol=1e-12, atol=1e-12 * np.abs(R0).max())
        if jac:
            assert np.allclose(J, J0, rtol=1e-12, atol=1e-12 * np.abs(J0).max())
    r, j = residual(p, Z[0], N)
    r0, j0 = numpy_path(residual, p, Z[0], N)
    assert np.allclose(r, r0, rtol=1e-12, atol=1e-12 * np.abs(r0).max())
    assert np.allclose(j, j0, rtol=1e-12, atol=1e-12 * np.abs(j0).max())


@needs_numba
@pytest.mark.parametrize("label", ["EE", "BE psi=pi/4 mu=0.5", "BB H=10"])
def test_sweeps_agree(label, numpy_path):
    case, kw = CURVES[label]
    Us = np.linspace(0.1, 3.0, 30)
    fast = sweep(case, Us, tol=1e-8, **kw)
    slow = numpy_path(sweep, case, Us, tol=1e-8, **kw)
    for a, b in zip(fast, slow):
        assert a.converged == b.converged
        if a.converged:
            assert a.nodes == b.nodes
            assert a.stress_ratio == pytest.approx(b.stress_ratio, rel=1e-12)
            assert a.thickness == pytest.approx(b.thickness, rel=1e-12)


def test_other_forms_take_the_numpy_path():
    from theory.model import G0Paper

    class MyG0(G0Paper):
        pass

    p = make_problem("EE", 1.0, Model(g0=MyG0()))
    assert compiled.setup(p) is None
    p = make_problem("BB", 1.0, Model(), psi=math.pi / 4, H=10, wall_slip=0.1)
    assert compiled.setup(p) is None
