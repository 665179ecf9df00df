"""Standard errors of time averages from block sums, accounting for correlation.

Each block holds *sums* over its frames (counts, volumes, m v, ...).  A quantity is a function
of summed arrays (e.g. ``u = sum(m v) / sum(m)``), so a block of blocks is just the sum of its
parts.  The standard error follows Flyvbjerg & Petersen (J. Chem. Phys. 91, 461 (1989)): merge
neighbouring blocks pairwise, level after level; at each level the scatter of the block values
gives an estimate ``sqrt(var / (n - 1))``; once blocks are longer than the correlation time the
estimates reach a plateau.  We take the largest estimate over the levels that still have at
least :data:`MIN_BLOCKS` blocks (a conservative reading of the plateau); the first level counts
whatever its size.
"""

from __future__ import annotations

import warnings

import numpy as np

#: Fewest blocks at a level for its scatter to count (with fewer the variance estimate is too
#: noisy: its relative error is about (2/(n-1))^(1/2), 53 percent at 8 blocks).
MIN_BLOCKS = 8


def merge_pairs(sums: dict) -> dict:
    """Sum neighbouring blocks (axis 0) pairwise; an odd last block is dropped."""
    out = {}
    for key, arr in sums.items():
        n = (arr.shape[0] // 2) * 2
        out[key] = arr[:n:2] + arr[1:n:2]
    return out


def blocked_se(sums: dict, quantity, min_blocks: int = MIN_BLOCKS):
    """Standard error of ``quantity(total sums)`` from the per-block sums.

    ``sums`` maps names to arrays with the block index first; ``quantity(d)`` maps a dict of
    arrays *without* the block axis to a dict of result arrays (vectorised over a leading axis
    is fine: it is called with the block axis kept, on arrays of shape (n_blocks, ...)).
    Returns a dict of standard errors with NaN where fewer than two blocks exist.
    """
    level = dict(sums)
    n = next(iter(level.values())).shape[0]
    best = None
    first = True
    while n >= 2 and (first or n >= min_blocks):
        values = quantity(level)
        se = {}
        for key, v in values.items():
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                var = np.nanvar(v, axis=0, ddof=1) if n > 1 else np.full(v.shape[1:], np.nan)
                se[key] = np.sqrt(var / n)
        if best is None:
            best = se
        else:
            best = {k: np.fmax(best[k], se[k]) for k in best}
        first = False
        level = merge_pairs(level)
        n = next(iter(level.values())).shape[0]
    if best is None:
        values = quantity({k: v[:1] for k, v in sums.items()})
        best = {k: np.full(v.shape[1:], np.nan) for k, v in values.items()}
    return best
