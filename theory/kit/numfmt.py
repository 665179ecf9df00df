"""Numbers as the tables and command lines print them: one place for every formatter.

A value that is missing, not a number, infinite or nan prints as ``-`` (right-aligned to the
width when one is given), so that a table of partial results keeps its columns.  A value with a
standard error prints to the precision of its error (:func:`format_pm`, :func:`to_error`): the
error to two significant digits, the value to the same decimal place.  An object's repr shows
the arguments it was made with (:func:`call_repr`).
"""

from __future__ import annotations

import decimal
import json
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


#: Significant digits of a printed standard error.
SE_DIGITS = 2
#: Digits enough for any double rounded to any decimal place of another.
_DECIMAL = decimal.Context(prec=1000, rounding=decimal.ROUND_HALF_UP)


def _rounded(x: float, places: int) -> str:
    """``x`` rounded half away from zero to ``places`` decimal places (a negative number of
    places rounds to tens, hundreds, ...), in plain notation, never ``-0``."""
    q = decimal.Decimal(repr(x)).quantize(decimal.Decimal(1).scaleb(-places), context=_DECIMAL)
    return format(q.copy_abs() if q.is_zero() else q, "f")


def to_error(x, se, spec: str = ".4g") -> tuple[str, str]:
    """``x`` and ``se`` as printed side by side: the error to SE_DIGITS significant digits and
    the value to the same decimal place (0.49608 and 0.01380 give ``0.496`` and ``0.014``), the
    rule of the Particle Data Group's Review without its one-digit range.  A value that is not a
    finite number prints as ``-``; an error that is not (or is 0) leaves the value to ``spec``
    and prints as ``-`` (``0``)."""
    v, e = finite(x), finite(se)
    if v is None:
        return MISSING, num(se, f".{SE_DIGITS}g")
    if e is None or e == 0:
        return format(v, spec), MISSING if e is None else "0"
    e = abs(e)
    places = SE_DIGITS - 1 - math.floor(math.log10(e))
    if decimal.Decimal(_rounded(e, places)) >= decimal.Decimal(10).scaleb(SE_DIGITS - 1 - places):
        places -= 1                                   # 0.0996 rounds to 0.10, not 0.100
    text = _rounded(v, places)
    if "+" in spec and not text.startswith("-"):
        text = "+" + text
    return text, _rounded(e, places)


def format_pm(x, se, spec: str = ".4g") -> str:
    """``x ± se`` to the precision of the error (:func:`to_error`): ``0.496 ± 0.014``; ``x ± 0``
    for an error of 0, and ``x`` alone (to ``spec``) when the error is not a finite number."""
    v, e = to_error(x, se, spec)
    return v if v == MISSING or e == MISSING else f"{v} ± {e}"


def call_repr(name: str, **fields) -> str:
    """``name(key=value, ...)``, each value by its repr: the repr of an object made with these
    arguments."""
    return f"{name}({', '.join(f'{k}={v!r}' for k, v in fields.items())})"


def to_json(obj) -> str:
    """One line of JSON of ``obj``: numpy numbers and arrays as plain ones, NaN and inf as null."""
    import numpy as np

    def default(o):
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        return str(o)

    def clean(o):
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(json.loads(json.dumps(obj, default=default))), allow_nan=False)
