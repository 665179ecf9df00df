"""Writing files so that nothing half-written looks complete.

Every file the project writes goes through :func:`atomic_write` (text or bytes) or
:func:`atomic_path` (a context manager for writers that need a path of their own: h5py,
matplotlib).  Both write to a hidden temporary name in the destination's folder, flush it to the
disk (``fsync``) and rename it over the destination, which POSIX makes atomic.  A write that
fails, for whatever reason (no space left, no permission, a read-only file system, an exception
of the writer, an interrupt), removes its temporary file; a failure of the file system raises
one :class:`~theory.kit.errors.FileWriteError` naming the destination and the cause (exit code 1).

:func:`make_folder` creates an output folder with the same one-line error.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from theory.kit.errors import FileWriteError

__all__ = ["atomic_path", "atomic_write", "make_folder", "save_figure", "write_error"]


def write_error(path, exc: OSError) -> FileWriteError:
    """The project's error for ``exc``, a failure of the file system while writing ``path``."""
    if isinstance(exc, FileWriteError):
        return exc
    cause = exc.strerror or str(exc) or type(exc).__name__
    return FileWriteError(path, cause, exc.errno)


def make_folder(path) -> Path:
    """Create the folder ``path`` (and its parents) if needed; a failure is a FileWriteError."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(path, exc) from exc
    return path


def _temporary_name(path: Path) -> Path:
    # hidden, in the same folder (a rename never crosses file systems), unique to this writer,
    # and ending like the destination so that writers that go by the suffix (matplotlib) agree
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}-{secrets.token_hex(3)}{path.suffix}")


def _sync(tmp: Path) -> None:
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path, *, fsync: bool = True) -> Iterator[Path]:
    """A temporary path to write, renamed to ``path`` when the block ends without an error.

    >>> with atomic_path(out / "profiles.h5") as tmp:       # doctest: +SKIP
    ...     with h5py.File(tmp, "w") as h5: ...

    The folder must exist.  On any exception the temporary file is removed; an ``OSError``
    becomes a :class:`~theory.kit.errors.FileWriteError` naming ``path``, anything else is raised
    unchanged.  ``fsync=False`` skips the flush, for files that only need to be whole, not to
    outlive a crash of the machine.
    """
    path = Path(path)
    tmp = _temporary_name(path)
    try:
        yield tmp
        if fsync:
            _sync(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from exc
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def atomic_write(path, data: str | bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically; returns ``path``."""
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    with atomic_path(path, fsync=False) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(raw)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
    return path


def save_figure(fig, path, dpi: int = 120, close: bool = True) -> Path:
    """Save a matplotlib figure to ``path`` atomically (the format from its suffix) and close it."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    finally:
        if close:
            import matplotlib.pyplot as plt

            plt.close(fig)
    return path
