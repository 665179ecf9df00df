"""Numbers as the tables and command lines print them: one place for every formatter.

A value that is missing, not a number, infinite or nan prints as ``-`` (right-aligned to the
width when one is given), so that a table of partial results keeps its columns.
"""

from __future__ import annotations

import math

MISSING = "-"


def finite(x) -> float | None:
    """``x`` as a finite float, or None (missing, not a number, inf or nan)."""
    if isinstance(x, bool):
        return float(x)
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def num(x, spec: str = ".4g", width: int | None = None) -> str:
    """``format(x, spec)``, or ``-`` for a value that is not a finite number; right-aligned to
    ``width`` when given."""
    v = finite(x)
    text = MISSING if v is None else format(v, spec)
    return text if width is None else f"{text:>{width}}"


def pm(x, se, spec: str = ".3f") -> str:
    """``x ± se``, or ``x`` alone when the standard error is not a finite number."""
    return f"{num(x, spec)} ± {num(se, spec)}" if finite(se) is not None else num(x, spec)
