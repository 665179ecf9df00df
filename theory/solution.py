"""The result of a solve (:class:`Solution`), the meaning of each status and regime, and the
builders of solutions from a state vector or from the reason there is none."""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from theory import chebyshev as cheb
from theory.collocation import _unpack, to_nu
from theory.kit.errors import ParameterError
from theory.kit.provenance import dataset_units
from theory.problem import Problem, _flux_and_slip

#: What each status means (the habit of scipy's solve_bvp TERMINATION_MESSAGES).
TERMINATION_MESSAGES = {
    "converged": "Newton converged, the Chebyshev coefficients decayed to the tolerance and the "
                 "independent residual check passed.",
    "max_iterations": "The maximum number of Newton iterations was reached without convergence.",
    "singular": "The Newton matrix is singular.",
    "out_of_domain": "The iteration left the physical domain 0 < nu < nu_s, s > 0, delta > 0.",
    "resolution": "The maximum number of collocation nodes was reached before the Chebyshev "
                  "coefficients decayed to the tolerance.",
    "residual": "Newton converged but the independent residual check between the nodes failed.",
    "no_solution": "No steady solution exists for these parameters.",
}

#: Units and meaning of a solution's profiles (at its Chebyshev nodes), for the results files
#: (datasets.toml's [solution]).
PROFILE_UNITS = dataset_units("solution")

#: Bands thinner than this (in d) are flagged: the continuum theory assumes many particles across.
THIN_BAND_THICKNESS = 1.0

REGIME_MESSAGES = {
    "continuum": "",
    "thin_band": "The band is thinner than THIN_BAND_THICKNESS = {limit:g} d (delta = {delta:.3g} d): the continuum "
                 "assumption of the theory (fields that vary slowly on the scale of a particle) fails here, so "
                 "these numbers solve the equations but do not describe a flow.",
}


def _node_profile(compute):
    """A profile at the nodes computed once, from a physical solution; NaN at every node of one
    that is not (``compute`` is not called)."""
    @functools.wraps(compute)
    def profile(self) -> np.ndarray:
        return compute(self) if self.physical else np.full(self.nu.shape, math.nan)

    return functools.cached_property(profile)


@dataclass(frozen=True)
class Solution:
    """The result of a solve, converged or not (check ``status`` or ``converged``).

    Frozen: every field is given when it is built; :func:`dataclasses.replace` makes a
    modified copy.

    Profiles are on the mesh ``y`` (in d, from the lower boundary); ``stress_ratio`` is s/p,
    ``thickness`` delta/d, ``inertial_parameter`` U/delta (velocities in (p/rho)^(1/2)).
    ``T`` and ``u`` are computed from ``nu`` on first use.
    """

    case: str
    U: float
    params: dict
    status: str
    message: str
    stress_ratio: float = math.nan
    thickness: float = math.nan
    y: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    nu: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    Q: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    slip_bottom: float = math.nan
    slip_top: float = math.nan
    iterations: int = 0
    nodes: int = 0
    residual: float = math.nan
    resolution: float = math.nan
    solve_time: float = 0.0
    limit: dict = field(default_factory=dict)
    boundary_conditions: dict = field(default_factory=dict)
    breaks: tuple = ()  # interfaces (in d) of a piecewise solution, where nu crosses a kink of g0
    piece_tails: tuple = ()  # the resolution gauge of each piece of a piecewise solution
    _z: np.ndarray | None = field(default=None, repr=False)
    _xn: np.ndarray | None = field(default=None, repr=False)  # nu_s - nu at the nodes of a piecewise solution
    _lu: tuple | None = field(default=None, repr=False)
    _problem: Problem | None = field(default=None, repr=False)

    @property
    def physical(self) -> bool:
        """Whether the profiles lie in 0 < nu < nu_s with s > 0 and delta > 0."""
        if self._problem is None or not self.nu.size or self._z is None:
            return False
        x = self._x()  # nu_s - nu, exact even where nu rounds to nu_s
        return bool(((self.nu > 0) & (x > 0)).all() and self.stress_ratio > 0 and self.thickness > 0)

    def _x(self):
        """nu_s - nu at the nodes, exactly (from the unknown w = ln(nu_s - nu))."""
        return self._xn if self._xn is not None else np.exp(self._z[:self.nodes])

    @property
    def _N(self) -> int:
        """The number of Lobatto intervals of the single-interval state ``_z`` (for a piecewise
        solution, the state it was started from, which continuation uses as a predictor)."""
        return len(self._z) // 2 - 2

    @property
    def pieces(self) -> int:
        """The number of Chebyshev pieces the profiles are given on (1 unless nu crosses a kink)."""
        return len(self.breaks) + 1

    def _split(self, values):
        """(values of each piece, edges in y) of node values."""
        edges = np.concatenate(([0.0], self.breaks, [self.thickness]))
        return np.asarray(values).reshape(self.pieces, -1), edges

    def integral(self, values) -> float:
        """int_0^delta values dy of values at the nodes (Clenshaw-Curtis on each piece)."""
        v, edges = self._split(values)
        W = cheb.grid(v.shape[1] - 1)[2]
        return float(np.diff(edges) @ (v @ W))

    def derivative(self, values) -> np.ndarray:
        """d/dy of values at the nodes (spectral differentiation on each piece)."""
        v, edges = self._split(values)
        D = cheb.grid(v.shape[1] - 1)[1]
        return ((v @ D.T) / np.diff(edges)[:, None]).reshape(-1)

    @_node_profile
    def T(self) -> np.ndarray:
        """Granular temperature T = p/(rho f1(nu)), in p/rho."""
        m = self._problem.model
        return 1.0 / (m.a1 * m.phi(self.nu, self._x())[0])

    @_node_profile
    def u(self) -> np.ndarray:
        """Mean velocity, from u(0) = slip_bottom and u' = s B(nu) integrated spectrally."""
        B = self._problem.model.interior(self.nu, self._x())[2]
        parts, edges = self._split(B)
        u, start = [], self.slip_bottom
        for b, length in zip(parts, np.diff(edges)):
            u.append(start + length * self.stress_ratio * cheb.cumulative(b))
            start = u[-1][-1]
        return np.concatenate(u)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def regime(self) -> str:
        """``thin_band`` where delta < THIN_BAND_THICKNESS (continuum assumption fails), else
        ``continuum``; independent of ``status``, which describes the numerics."""
        d = self.thickness
        return "thin_band" if math.isfinite(d) and 0 < d < THIN_BAND_THICKNESS else "continuum"

    @property
    def regime_message(self) -> str:
        return REGIME_MESSAGES[self.regime].format(limit=THIN_BAND_THICKNESS, delta=self.thickness)

    @property
    def success(self) -> bool:
        return self.converged

    @property
    def inertial_parameter(self) -> float:
        return self.U / self.thickness if self.thickness and math.isfinite(self.thickness) else math.nan

    def profile(self, y_new) -> dict:
        """nu, u, T, Q interpolated (spectrally) at positions y_new in d, 0 <= y <= delta."""
        if not self.converged:
            raise ValueError(f"solution has status {self.status!r}: no profile to interpolate")
        y_new = np.asarray(y_new, dtype=float)
        if np.any(y_new < -1e-12 * self.thickness) or np.any(y_new > self.thickness * (1 + 1e-12)):
            raise ParameterError("y", None, f"must lie in [0, delta] = [0, {self.thickness:.6g}]")
        vals = self.interpolate(np.vstack([self.nu, self.u, self.T, self.Q]), y_new.ravel())
        return {k: vals[i].reshape(y_new.shape) for i, k in enumerate(("nu", "u", "T", "Q"))}

    def interpolate(self, values, y) -> np.ndarray:
        """Node values (last axis) interpolated spectrally, piece by piece, at positions y in d."""
        values = np.asarray(values, dtype=float)
        y = np.clip(np.atleast_1d(np.asarray(y, dtype=float)), 0.0, self.thickness)
        edges = np.concatenate(([0.0], self.breaks, [self.thickness]))
        lead = values.shape[:-1]
        parts = values.reshape(lead + (self.pieces, -1))
        piece = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, self.pieces - 1)
        out = np.empty(lead + y.shape)
        for k in range(self.pieces):
            sel = piece == k
            if sel.any():
                t = np.clip((y[sel] - edges[k]) / (edges[k + 1] - edges[k]), 0.0, 1.0)
                out[..., sel] = cheb.interpolate(parts[..., k, :], t)
        return out

    def summary(self) -> dict:
        """A JSON-ready dict (non-finite numbers become None)."""
        def num(x):
            return float(x) if x is not None and math.isfinite(x) else None

        d = {"case": self.case, "U": self.U, "stress_ratio": num(self.stress_ratio),
             "thickness": num(self.thickness), "status": self.status, "message": self.message,
             "converged": self.converged, "regime": self.regime, "regime_message": self.regime_message,
             "thin_band_threshold": THIN_BAND_THICKNESS, "inertial_parameter": num(self.inertial_parameter),
             "slip_bottom": num(self.slip_bottom), "slip_top": num(self.slip_top),
             "nu_bottom": num(self.nu[0]) if self.nu.size else None,
             "nu_top": num(self.nu[-1]) if self.nu.size else None,
             "nu_max": num(self.nu.max()) if self.nu.size else None,
             "nu_min": num(self.nu.min()) if self.nu.size else None,
             "iterations": self.iterations, "nodes": self.nodes, "residual": num(self.residual),
             "solve_time_s": self.solve_time, **{k: v for k, v in self.params.items() if not callable(v)}}
        if self.breaks:
            d["pieces"] = self.pieces
            d["breaks"] = [float(b) for b in self.breaks]
            d["piece_tails"] = [float(t) for t in self.piece_tails]
        if self.boundary_conditions:
            d["boundary_conditions"] = self.boundary_conditions
        if self.limit:
            d["limit"] = {k: num(v) if isinstance(v, float) else v for k, v in self.limit.items()}
        return d

    def report(self) -> str:
        lines = [f"case {self.case}, U = {self.U:g} (p/rho)^1/2: {self.status}", f"  {self.message}"]
        if self.regime != "continuum":
            lines.append(f"  regime {self.regime}: {self.regime_message}")
        if self.converged:
            lines += [f"  s/p            = {self.stress_ratio:.10g}",
                      f"  delta/d        = {self.thickness:.10g}",
                      f"  U/delta        = {self.inertial_parameter:.6g}",
                      f"  slips          = {self.slip_bottom:.6g} (bottom), {self.slip_top:.6g} (top)",
                      f"  nu             = {self.nu.min():.6g} .. {self.nu.max():.6g}",
                      f"  nodes, iters   = {self.nodes}, {self.iterations}; residual {self.residual:.2e}"]
        return "\n".join(lines)


def _build_solution(problem: Problem, case: str, params: dict, z, N, status, iters, t0, resolution=math.nan,
                    message=None, limit=None, lu=None, slips=None, residual=math.nan, solve_time=None,
                    profile=None) -> Solution:
    """The Solution of the single-interval state ``z`` on N intervals (None: no state).

    ``slips`` (bottom, top) are taken as given (the residual check evaluates them at the same
    state), else computed where the state is physical; ``profile`` gives the node fields of a
    piecewise solution (y, nu, Q, nodes, breaks, piece_tails, _xn) in place of those of ``z``;
    ``solve_time`` defaults to the time since ``t0``."""
    fields = dict(case=case, U=problem.U, params=params, status=status,
                  message=message or TERMINATION_MESSAGES[status], iterations=iters, nodes=N + 1,
                  resolution=resolution, residual=residual, limit=limit or {}, _problem=problem, _lu=lu)
    if z is not None:
        w, Q, s, delta = _unpack(z, N)
        s, delta = float(s), float(delta)
        fields.update(_z=z, stress_ratio=s, thickness=delta, y=delta * cheb.grid(N)[0], nu=to_nu(problem, w),
                      Q=Q.copy())
        if profile is not None:
            fields.update(profile)
        if slips is None:
            nu = fields["nu"]
            x = fields["_xn"] if fields.get("_xn") is not None else np.exp(w)
            if nu.size and ((nu > 0) & (x > 0)).all() and s > 0 and delta > 0:
                m = problem.model
                slips = (float(_flux_and_slip(m, problem.bottom, float(nu[0]), s)[1][0]),
                         float(_flux_and_slip(m, problem.top, float(nu[-1]), s)[1][0]))
        if slips is not None:
            fields.update(slip_bottom=slips[0], slip_top=slips[1])
    fields["solve_time"] = time.perf_counter() - t0 if solve_time is None else solve_time
    return Solution(**fields)


def _no_shear(case, U, params, t0):
    return Solution(case=case, U=U, params=params, status="no_solution",
                    message="U = 0: without shear there is no steady collisional flow (s = 0 and the "
                            "dissipation C/s diverges).", solve_time=time.perf_counter() - t0)


def _no_band(case, U, params, limit, t0):
    return Solution(case=case, U=U, params=params, status="no_solution", limit=limit,
                    message=(f"No BE band for U <= U_min = {limit['U_min']:.6g}: as U -> U_min the band "
                             f"collapses to zero thickness (delta -> 0, s/p -> {limit['stress_ratio']:.6g})."),
                    solve_time=time.perf_counter() - t0)


def _solution_of(sol: Solution, problem: Problem) -> Solution:
    """``sol`` with the boundary conditions of ``problem`` recorded."""
    return replace(sol, boundary_conditions={"bottom": problem.bottom.conditions, "top": problem.top.conditions})
