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


def write_results_page(name: str, title: str, body: str, command: str):
    """Write ``docs/results/<name>.md``: the benchmark's own results page, with its title, the
    command that wrote it, the date and the machine (CPU model, cores, Python), then ``body``
    (Markdown). Written atomically; returns its path."""
    import datetime
    import os
    import platform
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    head = (f"# {title}\n\n"
            f"Written by `{command}` on {datetime.date.today().isoformat()}; machine: {cpu}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}. Run the command again to "
            f"measure this machine; the page is rewritten whole.\n\n")
    path = root / "docs" / "results" / f"{name}.md"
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
    """Run a benchmark's ``main()`` with what it prints also kept, and when it ends well (exit
    status 0) write that printout as its results page, docs/results/<name>.md
    (:func:`write_results_page`, with the command line that ran it); then exit with its status.
    A benchmark that another runs as a part of its own (``SHEARBAND_NO_PAGE=1`` in its
    environment) writes no page of its own."""
    import os
    import sys
    from pathlib import Path

    tee = _Tee(sys.stdout)
    sys.stdout = tee
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code
    finally:
        sys.stdout = tee.out
    if code in (0, None) and os.environ.get("SHEARBAND_NO_PAGE") != "1":
        script = Path(sys.argv[0])
        try:
            script = script.resolve().relative_to(Path(__file__).resolve().parents[1])
        except ValueError:
            pass
        command = " ".join(["python", str(script), *sys.argv[1:]])
        page = write_results_page(name, title, "```\n" + "".join(tee.parts).rstrip() + "\n```\n", command)
        print(f"wrote {page}")
    sys.exit(code)
