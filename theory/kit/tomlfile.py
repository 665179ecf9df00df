"""The project's TOML files (scene files, model files): reading one, checking its numbers,
writing one.

:func:`read` and :func:`check_range` turn what is wrong into one
:class:`~theory.kit.errors.ParameterError` naming the file or the key (one line, exit code 2 on the
command line); :func:`check_range` also checks the flags that stand for a file's keys.
:func:`dumps` writes the layout both kinds of file use: the top-level keys, then each table
(``[name]``, its sub-tables as ``[name.sub]``) and array of tables (``[[name]]``).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from theory.kit.errors import ParameterError

__all__ = ["check_range", "dumps", "read", "value"]


def read(path, key: str, folder: str = "give a TOML file") -> dict:
    """The parsed TOML of the file ``path``, named on the command line by ``key`` (``scene``,
    ``--model``).  A missing file, a folder (``folder`` says what to give instead), a file that
    is not UTF-8 text and one that is not valid TOML are each a ParameterError of ``key``."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(key, str(p), "file not found") from None
    except IsADirectoryError:
        raise ParameterError(key, str(p), f"is a folder; {folder}") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(key, str(p), f"is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset "
                             f"{exc.start}); a TOML file is UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(key, str(p), f"is not valid TOML ({exc})") from None


def check_range(name, value, lo=None, hi=None, lo_open=True, hi_open=True, where="", why=""):
    """``value`` as a float; a ParameterError of ``name`` (in ``where``, the file or table)
    unless it is a finite number with lo < value < hi (bounds open or closed as given, None for
    none); ``why``, when given, follows the allowed range in the message (the reason of a bound)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(name, value, "must be a finite number", where)
    bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
    bad_hi = hi is not None and (value >= hi if hi_open else value > hi)
    if bad_lo or bad_hi:
        left = "" if lo is None else ("(" if lo_open else "[") + f"{lo:g}"
        right = "" if hi is None else f"{hi:g}" + (")" if hi_open else "]")
        if lo is not None and hi is not None:
            allowed = f"must lie in {left}, {right}"
        elif lo is not None:
            allowed = f"must be {'>' if lo_open else '>='} {lo:g}"
        else:
            allowed = f"must be {'<' if hi_open else '<='} {hi:g}"
        raise ParameterError(name, value, f"{allowed} ({why})" if why else allowed, where)
    return float(value)


def value(v) -> str:
    """One TOML value: a bool, number (``repr``: nan and inf are TOML's too), string, list, or a
    numpy scalar."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, str):
        # a basic string: JSON's escapes of quote, backslash and control characters are TOML's
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if hasattr(v, "item"):  # numpy scalars
        return value(v.item())
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_tables(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _table(lines: list, name: str, table: dict, header: str = "") -> None:
    """The lines of one table under ``header``: its keys, a blank line, then its tables."""
    if header:
        lines.append(header)
    tables = []
    for k, v in table.items():
        if isinstance(v, dict) or _is_tables(v):
            tables.append((f"{name}.{k}" if name else k, v))
        else:
            lines.append(f"{k} = {value(v)}")
    lines.append("")
    for full, v in tables:
        for item in (v if isinstance(v, list) else [v]):
            _table(lines, full, item, f"[[{full}]]" if isinstance(v, list) else f"[{full}]")


def dumps(data: dict, header: str = "") -> str:
    """TOML text of a mapping (scalars, lists, tables and arrays of tables), with ``header`` as
    comment lines on top."""
    lines = [f"# {h}" for h in header.splitlines()]
    _table(lines, "", data)
    return "\n".join(lines).rstrip() + "\n"
