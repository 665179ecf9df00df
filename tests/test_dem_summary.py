"""The regime's overlap rule shared by the cases' summaries (dem.summary.overlap_regime)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dem.summary import OVERLAP_LIMIT, overlap_regime


def test_overlap_rule_by_hand():
    # 99 rows at 0.004 d and one at 0.05 d: the largest is the outlier, the 99 % quantile (numpy's
    # linear interpolation, at position 0.99 * 99 = 98.01 of the sorted rows) is
    # 0.004 + 0.01 * (0.05 - 0.004)
    rows = np.r_[np.full(99, 0.004), 0.05]
    r = overlap_regime(rows)
    assert r["max_overlap"] == 0.05
    assert r["overlap_p99"] == pytest.approx(0.004 + 0.01 * 0.046, rel=1e-12)
    assert r["overlap_ok"] and r["overlap_limit"] == OVERLAP_LIMIT
    assert not overlap_regime(np.full(10, 1.5 * OVERLAP_LIMIT))["overlap_ok"]
    empty = overlap_regime([])
    assert math.isnan(empty["max_overlap"]) and not empty["overlap_ok"]


def test_overlap_rule_does_not_grow_with_the_production():
    """The largest overlap of a production grows with its length (an extreme of more rows); the
    rule's quantile does not: rows drawn from one law (a gamma law of mean 0.003 d), 300 and
    30000 of them."""
    rng = np.random.default_rng(5)
    short, long = (overlap_regime(rng.gamma(9.0, 0.003 / 9.0, n)) for n in (300, 30000))
    assert long["max_overlap"] > short["max_overlap"] * 1.1
    assert long["overlap_p99"] == pytest.approx(short["overlap_p99"], rel=0.1)
