"""The ``shearband`` command: one parser, each package's subcommands registered statically.

The dependencies point down: this module, at the top of the layers (benchmarks/architecture.py),
imports the ``register(subparsers)`` of :mod:`comparison.cli.theory` (solve, sweep, simple-shear,
transition, paper), :mod:`comparison.cli.dem` (dem deck, dem run), :mod:`comparison.cli.measure`
(extract), :mod:`comparison.cli.bb` (compare, decompose, bands), :mod:`comparison.cli.ss`
(calibrate) and :mod:`comparison.cli.pipeline` (validate, sweep-dem, slurm, gather); they share
:mod:`comparison.cli.common`.  None of them imports this module.

Errors are one line on stderr, ``shearband COMMAND: error: ...``, and the exit code says what
kind: 2 for bad input (:class:`~theory.kit.errors.ParameterError`, an input file that cannot be
read), 1 for a failure of the work (no convergence, LAMMPS, the file system).  A message of
several lines (LAMMPS's log tail) shows its first line; ``-v`` shows the rest.  A library's
warning is one line too, ``shearband COMMAND: warning: ...``, without its source line.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import warnings

# One BLAS thread, unless the user asks for more, set before numpy loads: the command's arrays
# are small, a sweep runs one process per core, and `dem run` shares the cores with the MPI
# ranks.  OpenBLAS's default, a thread per core, costs CPU at every start and gains nothing here
# (`/usr/bin/time python -c 'import numpy'` on the 2-core machine: 0.27 s of CPU, 0.17 s with one).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from comparison.cli import bb as bb_cli  # noqa: E402 - after the BLAS setting
from comparison.cli import dem as dem_cli  # noqa: E402
from comparison.cli import measure as measure_cli  # noqa: E402
from comparison.cli import pipeline as pipeline_cli  # noqa: E402
from comparison.cli import ss as ss_cli  # noqa: E402
from comparison.cli import theory as theory_cli  # noqa: E402
from comparison.cli.common import EXIT_FAILED, EXIT_OK, Parser  # noqa: E402
from theory.kit.errors import ShearbandError  # noqa: E402
from theory.kit.provenance import shearband_version  # noqa: E402

#: Each package's ``register(subparsers)``, in the order of ``shearband --help``.
REGISTER = (theory_cli.register, dem_cli.register, measure_cli.register, bb_cli.register, ss_cli.register,
            pipeline_cli.register)


class _Version(argparse.Action):
    """``--version``: print ``shearband X.Y.Z`` on stdout and exit 0 (the version is looked up
    only when asked for)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"shearband {shearband_version()}")
        parser.exit(EXIT_OK)


def build_parser() -> Parser:
    parser = Parser(prog="shearband", description="Kinetic theory of dense granular shear bands beside LAMMPS DEM")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (and whole error messages)")
    parser.add_argument("--version", action=_Version, help="print the version of shearband and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for register in REGISTER:
        register(sub)
    return parser


def error_line(exc: BaseException) -> tuple[str, int]:
    """The one-line message and the exit code of an error that ends a command."""
    if isinstance(exc, ShearbandError):
        return str(exc), getattr(exc, "exit_code", EXIT_FAILED)
    if isinstance(exc, OSError):       # the file system: a folder not writable, a full disk, ...
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc}", EXIT_FAILED
    raise exc


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * args.verbose, format="%(levelname)s %(name)s: %(message)s")
    command = args.command

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        # a warning of a library (numpy's RuntimeWarning, ...) as one line, without its source line
        first = (str(message).splitlines() or [""])[0]
        print(f"shearband {command}: warning: {category.__name__}: {first}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line_warning
            return args.func(args)
    except BrokenPipeError:  # output piped into head and the like
        sys.stderr.close()
        return EXIT_OK
    except (ShearbandError, OSError) as exc:
        message, code = error_line(exc)
        first, _, rest = message.partition("\n")
        print(f"shearband {command}: error: {first}", file=sys.stderr)
        if rest and args.verbose:
            print(rest, file=sys.stderr)
        return code
    except KeyboardInterrupt:
        print(f"shearband {command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
