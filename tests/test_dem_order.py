"""Crystallisation check and blocking statistics, on inputs with known answers."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal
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


def test_blocked_standard_error_by_hand():
    x = np.tile([1.0, -1.0], 32)                 # 64 values; pairs average to 0
    e = stats.blocked_se(x)
    assert e.mean == 0.0
    assert e.se == pytest.approx(math.sqrt(64 / 63) / 8)      # level 0: std (ddof 1) / sqrt(64)
    x = np.repeat([1.0, -1.0], 16)               # 32 values in two runs of 16: correlated
    e = stats.blocked_se(x)                      # level 1: 16 pair means, 8 of 1 and 8 of -1
    assert e.se == pytest.approx(1.0 / math.sqrt(15), rel=1e-12) and e.block == 2


def _ar1(a: float, n: int, realisations: int, seed: int) -> np.ndarray:
    """Stationary AR(1) series of unit variance: x[i] = a x[i-1] + (1 - a^2)^(1/2) noise."""
    rng = np.random.default_rng(seed)
    burn = int(20 / (1 - a))
    noise = rng.normal(size=(realisations, n + burn))
    return signal.lfilter([math.sqrt(1 - a * a)], [1.0, -a], noise, axis=1)[:, burn:]


def _ar1_se(a: float, n: int) -> float:
    """Exact standard error of the mean of n samples of that series."""
    return math.sqrt(((1 + a) / (1 - a) - 2 * a * (1 - a ** n) / (n * (1 - a) ** 2)) / n)


@pytest.mark.parametrize("n, blocking_at_most, estimate_within", [(620, 0.7, 0.2), (2000, 0.85, 0.1)])
def test_estimate_is_honest_where_blocking_is_too_short(n, blocking_at_most, estimate_within):
    """A series only 9 or 30 correlation times long (tau = (1 + a)/(1 - a) = 66 samples, like the
    gap of a short production): blocking with 16 blocks or more never reaches its plateau and
    reports 0.6 or 0.75 of the true standard error; the estimate the harness uses comes within
    20 or 10 % of it on average (rms over 300 series, against the exact AR(1) value)."""
    a = 0.97
    x = _ar1(a, n, 300, seed=n)
    exact = _ar1_se(a, n)
    rms = lambda v: math.sqrt(float(np.mean(np.square(v))))  # noqa: E731
    est = [stats.estimate(r) for r in x]
    assert rms([stats.blocked_se(r).se for r in x]) < blocking_at_most * exact
    assert rms([e.se for e in est]) == pytest.approx(exact, rel=estimate_within)
    # tau and the effective number of samples follow the reported error
    tau = (1 + a) / (1 - a)
    assert np.median([e.n_eff for e in est]) == pytest.approx(n / tau, rel=0.5)
    assert all(e.n_eff == pytest.approx(e.n / e.tau) for e in est)
    assert not any(e.reliable for e in est if e.n_eff < stats.N_EFF_RELIABLE)
    # blocks of at most n/16 samples are too short to show the plateau: the error is flagged as
    # one that cannot be confirmed (a series 300 times tau long shows it: next test)
    assert np.mean([e.plateau for e in est]) < 0.05


def test_plateau_is_seen_when_the_series_is_long_enough():
    """White noise levels off at once; AR(1) with tau = 66 samples levels off within a series
    of 20000 (blocks up to 1250 samples, 19 tau), and its error is then confirmed."""
    rng = np.random.default_rng(6)
    assert all(stats.estimate(rng.normal(size=620)).reliable for _ in range(50))
    est = [stats.estimate(r) for r in _ar1(0.97, 20000, 50, seed=7)]
    assert np.mean([e.reliable for e in est]) > 0.9
    assert math.sqrt(np.mean([e.se ** 2 for e in est])) == pytest.approx(_ar1_se(0.97, 20000), rel=0.1)


def test_estimate_of_white_and_anticorrelated_noise():
    rng = np.random.default_rng(4)
    x = rng.normal(size=4096)
    e = stats.estimate(x)
    assert e.se == pytest.approx(1 / 64, rel=0.1) and e.tau == pytest.approx(1.0, rel=0.2) and e.reliable
    # an anticorrelated series (a wall that oscillates about its mean): the error never falls
    # below the naive one, whatever the sum of the autocorrelation gives
    y = x[1:] - x[:-1]
    e = stats.estimate(y)
    assert e.se >= y.std(ddof=1) / math.sqrt(len(y)) and e.mean == pytest.approx(y.mean())
    assert stats.geyer_tau(y) < 0.2  # its true tau is 0
    # too short to say
    assert math.isinf(stats.estimate(x[:10]).se) and stats.estimate([]).n == 0


def test_control_variates_remove_what_the_long_run_mean_does_not_keep():
    """y = a + w + c (p - 1) + b v with w white (sigma 0.1), p = 1 + (e_i - e_(i-1)) a pinned
    pressure (its running mean reaches 1 as 1/n, as a servo-held wall's) and v white of known mean
    0: the mean of y is a; the plain estimate counts the pressure's noise as if it were kept and
    reports 2.8 times the scatter of the means; the control-variate means scatter as the white part alone (over 300
    series within 10 %), and their estimate reports that within its own upward bias (the largest
    of the blocking levels: 0 to +20 % on white noise); an exactly linear y leaves the constant a."""
    rng = np.random.default_rng(11)
    n, reps, a, c, b = 2048, 300, 0.43, 0.4, 0.2
    e = rng.normal(size=(reps, n + 1))
    p = 1.0 + (e[:, 1:] - e[:, :-1])
    v = rng.normal(size=(reps, n))
    y = a + 0.1 * rng.normal(size=(reps, n)) + c * (p - 1.0) + b * v
    known = np.array([1.0, 0.0])
    cv = [stats.control_variates(y[k], np.column_stack([p[k], v[k]]), known) for k in range(reps)]
    exact = 0.1 / math.sqrt(n)   # the white part; v's share leaves with its regression
    means = np.array([z.mean() for z in cv])
    rms = lambda x: math.sqrt(float(np.mean(np.square(x))))  # noqa: E731
    assert abs(means.mean() - a) < 4 * exact / math.sqrt(reps)
    assert means.std(ddof=1) == pytest.approx(exact, rel=0.1)
    assert 0.95 * exact < rms([stats.estimate(z).se for z in cv]) < 1.2 * exact
    # the plain series: its means scatter as w and v, (0.1^2 + b^2)^(1/2)/n^(1/2); its estimate is
    # the naive error of all three parts, (0.1^2 + b^2 + 2 c^2)^(1/2)/n^(1/2), 2.8 times that
    assert np.std(y.mean(axis=1), ddof=1) == pytest.approx(math.hypot(0.1, b) / math.sqrt(n), rel=0.1)
    plain = rms([stats.estimate(r).se for r in y])
    assert plain == pytest.approx(math.sqrt(0.01 + b * b + 2 * c * c) / math.sqrt(n), rel=0.05)
    lin = a + c * (p[0] - 1.0) + b * v[0]
    assert np.allclose(stats.control_variates(lin, np.column_stack([p[0], v[0]]), known), a, atol=1e-12)


def test_steady_state_after_a_transient():
    t = np.arange(0, 100, 0.05)
    rng = np.random.default_rng(3)
    x = 0.4 + 0.3 * np.exp(-t / 5.0) + rng.normal(0, 0.05, len(t))
    start = stats.steady_since(t, [x], window=5.0, t0=0.0)
    assert start is not None and 10.0 <= start <= 30.0
    assert stats.steady_since(t[t < 12], [x[t < 12]], window=5.0, t0=0.0) is None


def test_y6m_is_scipys_spherical_harmonic():
    """order.y6m (numpy, so that a run's summary needs no scipy) against scipy.special.sph_harm_y,
    the poles and the equator included."""
    from scipy.special import sph_harm_y

    rng = np.random.default_rng(5)
    theta = np.concatenate([[0.0, math.pi, math.pi / 2], np.arccos(rng.uniform(-1, 1, 500))])
    phi = np.concatenate([[0.3, -2.0, 1.0], rng.uniform(-math.pi, math.pi, 500)])
    want = np.stack([sph_harm_y(6, m, theta, phi) for m in range(-6, 7)], axis=1)
    np.testing.assert_allclose(order.y6m(theta, phi), want, rtol=0, atol=1e-13)


def test_layer_bonds_are_the_kd_tree_pairs():
    """The bonds of a layer periodic in x and z (sorted in y, nearest image) are exactly the pairs
    scipy's periodic k-d tree finds within the cutoff, with vectors x_j - x_i."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(6)
    Lx, Lz, n = 5.0, 4.0, 300
    pos = np.column_stack([rng.uniform(-3, 8, n), rng.uniform(0, 12, n), rng.uniform(-1, 6, n)])  # unwrapped x, z
    pairs, dv = order.layer_bonds(pos, Lx, Lz, order.CUTOFF)
    wrapped = np.column_stack([np.mod(pos[:, 0], Lx), pos[:, 1], np.mod(pos[:, 2], Lz)])
    want = cKDTree(wrapped, boxsize=[Lx, 100.0, Lz]).query_pairs(order.CUTOFF)
    assert len(want) > 100 and {tuple(p) for p in pairs.tolist()} == want
    assert np.all(pairs[:, 0] < pairs[:, 1])
    d = wrapped[pairs[:, 1]] - wrapped[pairs[:, 0]]
    d[:, 0] -= np.round(d[:, 0] / Lx) * Lx
    d[:, 2] -= np.round(d[:, 2] / Lz) * Lz
    np.testing.assert_allclose(dv, d, atol=1e-12)
