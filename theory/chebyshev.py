"""Chebyshev tools on the unit interval xi in [0, 1] (Trefethen, Spectral Methods in MATLAB).

Nodes are the Chebyshev-Lobatto points ``xi_j = (1 - cos(pi j/N))/2``, j = 0..N, so that
``xi_0 = 0`` is the lower boundary and ``xi_N = 1`` the upper one.  Rectangular collocation
(Driscoll & Hale 2016, IMA J. Numer. Anal. 36, 108) resamples a first-order ODE residual onto
the N first-kind points, which leaves one row per unknown function free for its boundary
condition without dropping an arbitrary node.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=64)
def grid(N: int):
    """(xi, D, W, P, PD) for N + 1 Lobatto nodes on [0, 1], cached and read-only.

    D:  (N+1, N+1) differentiation matrix d/dxi;
    W:  (N+1,) Clenshaw-Curtis quadrature weights for the integral over [0, 1];
    P:  (N, N+1) barycentric resampling from the Lobatto nodes to the N first-kind points;
    PD: P @ D.
    """
    if N < 2:
        raise ValueError(f"N must be >= 2, got {N}")
    j = np.arange(N + 1)
    x = np.cos(np.pi * j / N)  # 1 .. -1
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** j
    dX = x[:, None] - x[None, :]
    Dx = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    Dx -= np.diag(Dx.sum(axis=1))
    xi = (1.0 - x) / 2.0
    xi[0], xi[-1] = 0.0, 1.0
    D = -2.0 * Dx
    W = clenshaw_curtis(N) / 2.0
    t = np.cos(np.pi * (2 * np.arange(N) + 1) / (2 * N))
    P = barycentric_matrix(x, t)
    PD = P @ D
    for a in (xi, D, W, P, PD):
        a.setflags(write=False)
    return xi, D, W, P, PD


@lru_cache(maxsize=64)
def check_grid(N: int):
    """(xi_t, E, ED): a uniform grid of 2N + 3 cell centres in (0, 1), which avoids the nodes,
    with the matrices that evaluate the interpolant and its derivative there."""
    M = 2 * N + 3
    xi_t = (np.arange(M) + 0.5) / M
    x = np.cos(np.pi * np.arange(N + 1) / N)
    E = barycentric_matrix(x, 1.0 - 2.0 * xi_t)
    ED = E @ grid(N)[1]
    for a in (xi_t, E, ED):
        a.setflags(write=False)
    return xi_t, E, ED


@lru_cache(maxsize=64)
def check_grid_stacked(N: int):
    """(xi_t, [E; ED]): :func:`check_grid` with both matrices in one, for one product."""
    xi_t, E, ED = check_grid(N)
    E2 = np.vstack([E, ED])
    E2.setflags(write=False)
    return xi_t, E2


def clenshaw_curtis(N: int) -> np.ndarray:
    """Clenshaw-Curtis weights on [-1, 1] at x_j = cos(pi j/N) (Trefethen's clencurt)."""
    theta = np.pi * np.arange(N + 1) / N
    w = np.zeros(N + 1)
    v = np.ones(N - 1)
    inner = slice(1, N)
    if N % 2 == 0:
        w[0] = w[N] = 1.0 / (N**2 - 1)
        for k in range(1, N // 2):
            v -= 2.0 * np.cos(2 * k * theta[inner]) / (4 * k * k - 1)
        v -= np.cos(N * theta[inner]) / (N**2 - 1)
    else:
        w[0] = w[N] = 1.0 / N**2
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * theta[inner]) / (4 * k * k - 1)
    w[inner] = 2.0 * v / N
    return w


def _bary_weights(n1: int) -> np.ndarray:
    w = (-1.0) ** np.arange(n1)
    w[0] *= 0.5
    w[-1] *= 0.5
    return w


def barycentric_matrix(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Interpolation matrix from Chebyshev-Lobatto nodes ``x`` (in [-1, 1]) to points ``t``."""
    w = _bary_weights(len(x))
    diff = t[:, None] - x[None, :]
    exact = diff == 0.0
    diff[exact] = 1.0
    M = w[None, :] / diff
    M /= M.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    if rows.any():
        M[rows] = exact[rows].astype(float)
    return M


def interpolate(values: np.ndarray, xi_new) -> np.ndarray:
    """Evaluate the polynomial through values at the Lobatto nodes (last axis) at xi_new."""
    values = np.asarray(values)
    N = values.shape[-1] - 1
    x = np.cos(np.pi * np.arange(N + 1) / N)
    t = 1.0 - 2.0 * np.asarray(xi_new, dtype=float)
    return values @ barycentric_matrix(x, np.atleast_1d(t)).T


@lru_cache(maxsize=64)
def resampling_matrix(N_old: int, N_new: int) -> np.ndarray:
    """The matrix that interpolates values at N_old + 1 Lobatto nodes to N_new + 1 of them."""
    x = np.cos(np.pi * np.arange(N_old + 1) / N_old)
    M = barycentric_matrix(x, 1.0 - 2.0 * grid(N_new)[0])
    M.setflags(write=False)
    return M


def coefficients(values: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients of the interpolant through values at the Lobatto nodes."""
    values = np.asarray(values, dtype=float)
    return _coefficient_matrix(len(values) - 1) @ values


@lru_cache(maxsize=64)
def _coefficient_matrix(N: int) -> np.ndarray:
    """The DCT-I that maps nodal values to Chebyshev coefficients, as a matrix (for small N a
    matrix product is cheaper than a call into scipy.fft)."""
    import scipy.fft
    C = scipy.fft.dct(np.eye(N + 1), type=1, axis=0) / N
    C[0] /= 2.0
    C[-1] /= 2.0
    C.setflags(write=False)
    return C


def tail(values: np.ndarray) -> float:
    """Largest magnitude among the last three Chebyshev coefficients: a resolution gauge."""
    return float(np.abs(tail_matrix(len(values) - 1) @ np.asarray(values, dtype=float)).max())


@lru_cache(maxsize=64)
def tail_matrix(N: int) -> np.ndarray:
    """The last three rows of the coefficient matrix: nodal values -> the last three coefficients."""
    T = np.ascontiguousarray(_coefficient_matrix(N)[-3:])
    T.setflags(write=False)
    return T


def cumulative(values: np.ndarray) -> np.ndarray:
    """Indefinite integral from xi = 0 at the Lobatto nodes (spectrally accurate)."""
    N = len(values) - 1
    # integrate the series in x with the constant fixed at x = 1 (xi = 0); dxi = -dx/2
    ci = np.polynomial.chebyshev.chebint(coefficients(values), lbnd=1.0)
    x = np.cos(np.pi * np.arange(N + 1) / N)
    return -np.polynomial.chebyshev.chebval(x, ci) / 2.0
