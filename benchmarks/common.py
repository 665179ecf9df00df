"""The start of every benchmark script's command line: its description, ``--out`` and, for the
scripts that run LAMMPS, ``--np``; the scripts with a theory and a DEM part can leave either out."""

from __future__ import annotations

import argparse


def parser(doc: str, out: str, *, brief: bool = False, np: bool = False, parts: bool = False) -> argparse.ArgumentParser:
    """An ArgumentParser described by the script's docstring ``doc`` (its first line with
    ``brief``, else the whole text as written), with ``--out`` (the output folder, default
    ``out``); ``np`` adds ``--np`` (MPI ranks of each LAMMPS run, default 2), ``parts`` adds
    ``--no-dem`` and ``--no-theory``."""
    if brief:
        ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    else:
        ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=out, help=f"output folder (default {out})")
    if np:
        ap.add_argument("--np", type=int, default=2, help="MPI ranks of each LAMMPS run (default 2)")
    if parts:
        ap.add_argument("--no-dem", action="store_true", help="leave out the DEM part (no LAMMPS)")
        ap.add_argument("--no-theory", action="store_true", help="leave out the theory part")
    return ap
