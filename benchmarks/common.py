"""What the benchmark scripts share: the checkout's root, the start of their command line (its
description, ``--out`` and, for the scripts that run LAMMPS, ``--np``; the scripts with a theory
and a DEM part can leave either out) and their results pages in docs/results/."""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
from pathlib import Path

#: The checkout's root: the folder that holds benchmarks/, docs/, inputs/ and runs/.
ROOT = Path(__file__).resolve().parents[1]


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


def command_line() -> str:
    """The command that runs this process's script: ``python``, the script's path from the
    checkout's root (as given where it lies elsewhere), its arguments."""
    script = Path(sys.argv[0])
    try:
        script = script.resolve().relative_to(ROOT)
    except ValueError:
        pass
    return " ".join(["python", str(script), *sys.argv[1:]])


def write_results_page(name: str, title: str, body: str, command: str | None = None):
    """Write ``docs/results/<name>.md``: the benchmark's own results page, with its title, the
    command that wrote it (default :func:`command_line`), the date and the machine (CPU model,
    cores, Python), then ``body`` (Markdown). Written atomically; returns its path."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    head = (f"# {title}\n\n"
            f"Written by `{command or command_line()}` on {datetime.date.today().isoformat()}; machine: {cpu}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}. Run the command again to "
            f"measure this machine; the page is rewritten whole.\n\n")
    path = ROOT / "docs" / "results" / f"{name}.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(head + body.rstrip() + "\n")
    os.replace(tmp, path)
    return path


class _Tee:
    def __init__(self, out):
        self.out, self.parts = out, []

    def write(self, s):
        self.parts.append(s)
        return self.out.write(s)

    def flush(self):
        self.out.flush()

    def __getattr__(self, name):
        return getattr(self.out, name)


def run_with_page(name: str, title: str, main) -> None:
    """Run a benchmark's ``main()`` with what it prints also kept, and when it returns well
    (status 0 or None; not when it exits, as ``--help`` does) write that printout as its results
    page, docs/results/<name>.md (:func:`write_results_page`, with the command line that ran
    it); then exit with its status. A benchmark that another runs as a part of its own
    (``SHEARBAND_NO_PAGE=1`` in its environment) writes no page of its own."""
    tee = _Tee(sys.stdout)
    sys.stdout = tee
    returned = False
    try:
        code = main()
        returned = True
    except SystemExit as exc:
        code = exc.code
    finally:
        sys.stdout = tee.out
    if returned and code in (0, None) and os.environ.get("SHEARBAND_NO_PAGE") != "1":
        page = write_results_page(name, title, "```\n" + "".join(tee.parts).rstrip() + "\n```\n")
        print(f"wrote {page}")
    sys.exit(code)
