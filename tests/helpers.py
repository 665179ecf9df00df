"""Helpers that several test modules share (tests import this module, never one another).

``tiny``: the tiny BB scene of the DEM run tests.  ``tiny_toml``: a tiny BB scene file of the
validate and sweep tests (16 d^2 walls, at most 10 time units).  ``deck_parts``: the parameter,
contact and wall-fix lines of a rendered deck, for the tests that build small decks from the
real one.  ``kill_tree``: a harness process killed with every LAMMPS process it started.
``parameter_error``: the ParameterError a call raises.  ``central_differences``: a Jacobian by
finite differences.  ``assert_interior_matches_reference``: the ODE functions of a model against
the printed equations.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dem.process import descendants, kill_processes
from theory import reference, solve
from theory.kit.errors import ParameterError
from theory.kit.scene import Scene

TINY = dict(case="BB", U=1.0, H=5.0, psi="pi/4", dem={"wall_area": 25.0, "max_time": 30.0, "target_se": 0.02})


def tiny(name="tiny", **dem_changes) -> Scene:
    d = dict(TINY)
    d["dem"] = {**TINY["dem"], **dem_changes}
    return Scene.from_mapping({**d, "name": name})


def tiny_toml(name: str, U: float = 1.0) -> str:
    return f"""name = "{name}"
case = "BB"
U = {U}
H = 5.0
psi = "pi/4"

[dem]
wall_area = 16.0
max_time = 10.0
target_se = 0.05
"""


def deck_parts(text: str) -> tuple[list[str], list[str], list[str]]:
    lines = text.splitlines()
    units = next(i for i, ln in enumerate(lines) if ln.startswith("units"))
    params = [ln for ln in lines[:units] if ln.startswith("variable")]  # index and derived
    start = next(i for i, ln in enumerate(lines) if ln.startswith("pair_style"))
    stop = next(i for i, ln in enumerate(lines) if ln.startswith("timestep"))
    contact = lines[start:stop + 1]
    # each wall fix once, as the walls section defines it (the deck makes the top wall again
    # before each segment of shear and production)
    fixes = list(dict.fromkeys(ln for ln in lines if re.match(r"fix\s+(integrate|bottom_wall|top_load|top_wall)\s", ln)))
    load = [ln for ln in lines if ln.startswith("variable load")]
    return params, contact, load + fixes


def kill_tree(proc) -> list[int]:
    """Kill (SIGKILL) the process ``proc`` (a Popen started in a session of its own) and every
    process it started: the MPI launcher puts the LAMMPS ranks in sessions of their own, so they
    are named one by one.  Waits for ``proc``; returns the pids killed."""
    pids = [proc.pid] + descendants(proc.pid)
    kill_processes(pids, signal.SIGKILL)
    proc.wait()
    return pids


def parameter_error(make, *args, **kw) -> ParameterError:
    """The ParameterError that ``make(*args, **kw)`` raises (the test fails where it raises none)."""
    with pytest.raises(ParameterError) as info:
        make(*args, **kw)
    return info.value


def central_differences(f, z: np.ndarray, rel: float) -> np.ndarray:
    """The Jacobian of the vector function ``f`` at ``z`` by central differences, the step of
    entry k ``rel * max(1, |z[k]|)``."""
    columns = []
    for k in range(z.size):
        h = rel * max(1.0, abs(z[k]))
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        columns.append((f(zp) - f(zm)) / (2 * h))
    return np.stack(columns, axis=1)


def assert_interior_matches_reference(m, printed) -> None:
    """The ODE right-hand sides of ``m`` (``m.interior``: A, B, C) on seven volume fractions of
    the dense range against :func:`theory.reference.rhs` of ``printed`` (the model as the printed
    equations read it)."""
    nu = np.linspace(0.5, 0.585, 7)
    Q, s = -0.03, 0.42
    A, _, B, _, C, _ = m.interior(nu)
    dnu, du, dQ = reference.rhs(printed, nu, Q, s)
    np.testing.assert_allclose(Q * A, dnu, rtol=1e-13)
    np.testing.assert_allclose(s * B, du, rtol=1e-13)
    np.testing.assert_allclose(s * s * B - C / s, dQ, rtol=1e-12)


def assert_bb_solve_matches_reference(model, hand, U: float = 1.0) -> None:
    """A BB solve (H = 10, psi = pi/4) of ``model`` against the independent solve_bvp formulation
    (``theory.reference``) reading ``hand``, a model whose f2 is written out by hand: s/p and
    delta to 1e-8, from the solve's own profile, nudged, as the reference's guess."""
    sol = solve("BB", U, model=model)
    assert sol.converged, sol.message
    xi, y, p = reference.guess_from(sol)
    p = (p[0] * 1.03, p[1] * 0.97)
    s, delta, res = reference.solve_reference("BB", U, hand, psi=math.pi / 4, H=10.0,
                                              guess=(xi, y * np.array([[1.0], [1.0], [0.9], [1.0]]), p), tol=1e-9)
    assert res.status == 0, res.message
    assert s == pytest.approx(sol.stress_ratio, rel=1e-8)
    assert delta == pytest.approx(sol.thickness, rel=1e-8)


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """``shearband ARGS...`` run in this process (:func:`comparison.cli.main`, from ``cwd``, the
    project root by default): its exit status, stdout and stderr as a CompletedProcess, as a
    process of its own would give them (argparse's exits included).  For tests of what the
    command prints and returns; the process itself is the ``shearband`` fixture's."""
    from comparison.cli.main import main

    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    argv = [str(a) for a in args]
    try:
        os.chdir(cwd or Path(__file__).resolve().parents[1])
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(["shearband", *argv], code, out.getvalue(), err.getvalue())
