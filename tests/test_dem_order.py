"""Crystallisation check and blocking statistics, on inputs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dem import order, stats


def _fcc(n=6):
    a = math.sqrt(2.0)  # nearest neighbours at distance 1
    base = [(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)]
    pts = [((i + b[0]) * a, (j + b[1]) * a, (k + b[2]) * a) for i in range(n) for j in range(n) for k in range(n)
           for b in base]
    return np.array(pts), n * a


def test_q6_of_fcc_is_the_textbook_value():
    pts, L = _fcc()
    q = order.q6(pts, L, L)
    inner = (pts[:, 1] > 1.5) & (pts[:, 1] < L - 2.5)  # y is not periodic: skip the surfaces
    assert np.nanmean(q[inner]) == pytest.approx(0.5745, abs=1e-3)  # Steinhardt et al. 1983


def test_solid_fraction_tells_crystal_from_disorder():
    pts, L = _fcc()
    rng = np.random.default_rng(1)
    assert order.solid_fraction(pts + rng.normal(0, 0.05, pts.shape), L, L) > 0.95
    gas = rng.random((2000, 3)) * 12.0
    assert order.solid_fraction(gas, 12.0, 12.0) < 0.02


def test_blocked_se_of_white_noise_and_of_a_correlated_series():
    rng = np.random.default_rng(2)
    x = rng.normal(0.0, 1.0, 2**14)
    est = stats.blocked_se(x)
    assert est.se == pytest.approx(1 / math.sqrt(len(x)), rel=0.25)
    # AR(1) with coefficient a: the standard error grows by sqrt((1 + a)/(1 - a))
    a = 0.9
    y = np.empty_like(x)
    y[0] = x[0]
    for i in range(1, len(x)):
        y[i] = a * y[i - 1] + math.sqrt(1 - a * a) * x[i]
    est = stats.blocked_se(y)
    assert est.se == pytest.approx(math.sqrt((1 + a) / (1 - a)) / math.sqrt(len(y)), rel=0.3)
    assert est.block > 1


def test_steady_state_after_a_transient():
    t = np.arange(0, 100, 0.05)
    rng = np.random.default_rng(3)
    x = 0.4 + 0.3 * np.exp(-t / 5.0) + rng.normal(0, 0.05, len(t))
    start = stats.steady_since(t, [x], window=5.0, t0=0.0)
    assert start is not None and 10.0 <= start <= 30.0
    assert stats.steady_since(t[t < 12], [x[t < 12]], window=5.0, t0=0.0) is None
