"""What the benchmark scripts share: the checkout's root, the start of their command line (its
description, ``--out``, the run folders they read, ``--np`` for the scripts that run LAMMPS,
``--no-dem`` and ``--no-theory`` for those with both parts, ``--no-page``) and their results
pages in docs/results/."""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
from pathlib import Path

from dem.runfolder import RunFolder

#: The checkout's root: the folder that holds benchmarks/, docs/, inputs/ and runs/.
ROOT = Path(__file__).resolve().parents[1]


def parser(doc: str, out: str | None = None, *, brief: bool = False, np: bool = False, parts: bool = False,
           runs: bool = False, page: bool = False) -> argparse.ArgumentParser:
    """An ArgumentParser described by the script's docstring ``doc`` (its first line with
    ``brief``, else the whole text as written), with ``--out`` (the output folder, a Path,
    default ``out``) where ``out`` is given; ``runs`` adds the positional run folders (one or
    more RUN_DIR, Paths), ``np`` adds ``--np`` (MPI ranks of each LAMMPS run, default 2),
    ``parts`` adds ``--no-dem`` and ``--no-theory``, ``page`` adds ``--no-page`` (for a script
    that writes its results page itself)."""
    if brief:
        ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    else:
        ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if runs:
        ap.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR", help="run folders")
    if out is not None:
        ap.add_argument("--out", type=Path, default=Path(out), help=f"output folder (default {out})")
    if np:
        ap.add_argument("--np", type=int, default=2, help="MPI ranks of each LAMMPS run (default 2)")
    if parts:
        ap.add_argument("--no-dem", action="store_true", help="leave out the DEM part (no LAMMPS)")
        ap.add_argument("--no-theory", action="store_true", help="leave out the theory part")
    if page:
        ap.add_argument("--no-page", action="store_true", help="print only; write no docs/results page")
    return ap


def finished_runs(doc: str, case: str) -> list[RunFolder]:
    """The command line of a script that reads finished run folders (described by its docstring
    ``doc``; :func:`parser` with ``runs``): the finished runs of the case ``case`` ("BB", "SS")
    among its RUN_DIR arguments, in their order. The other folders are skipped, each with a line
    on stderr; none left is an argument error (exit status 2)."""
    ap = parser(doc, runs=True)
    found = []
    for path in ap.parse_args().runs:
        rf = RunFolder(path)
        why = rf.problem()
        if why is None and rf.scene.case != case:
            why = f"is a run of case {rf.scene.case}, not {case}"
        if why is None:
            found.append(rf)
        else:
            print(f"skipped {path}: {why}", file=sys.stderr)
    if not found:
        ap.error(f"no finished {case} run folder among the arguments")
    return found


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
