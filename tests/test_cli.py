"""The ``shearband`` command: one parser registered from each package, one default per flag,
exit codes by kind of failure, and the shape of the code (no import circle, no importlib, no
module over 600 lines)."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

import comparison.pipeline.validate
from comparison.cli.main import build_parser, error_line, main
from theory.kit.errors import FileWriteError, ParameterError, SolverError, WorkError

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import architecture  # noqa: E402


def _subparser(parser, *names):
    for name in names:
        action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        parser = action.choices[name]
    return parser


def _default(parser, dest):
    return next(a.default for a in parser._actions if a.dest == dest)


def test_every_package_registers_its_subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert {"solve", "sweep", "simple-shear", "transition", "paper", "dem", "extract", "compare", "calibrate",
            "bands", "validate", "sweep-dem", "slurm", "gather"} <= set(action.choices)


def test_the_same_flag_has_the_same_default_everywhere():
    """One default of the ranks for a DEM run and a sweep (one rank a scene, the sweep filling the
    cores with scenes); the main job, validate, on two ranks where there are two cores."""
    parser = build_parser()
    nps = {name: _default(_subparser(parser, *name.split()), "np") for name in ("dem run", "validate", "sweep-dem")}
    assert nps["dem run"] == nps["sweep-dem"] == 1, nps
    assert nps["validate"] == (2 if (os.cpu_count() or 1) >= 2 else 1), nps
    readers = {name: _default(_subparser(parser, name), "reader") for name in ("extract", "validate")}
    assert set(readers.values()) == {"numpy"}, readers


def _version_printed(capsys) -> str:
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    return capsys.readouterr().out


def test_version_prints_the_package_version(capsys):
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert metadata.version("shearband") == version          # the installed package is this tree's
    assert _version_printed(capsys) == f"shearband {version}\n"


def test_version_of_a_source_tree_that_is_not_installed(monkeypatch, capsys):
    def not_installed(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", not_installed)
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert _version_printed(capsys) == f"shearband {version}\n"


def test_exit_codes_by_kind_of_failure():
    assert error_line(ParameterError("--np", 0, "must be >= 1"))[1] == 2
    assert error_line(SolverError("max_iterations", "Newton did not converge"))[1] == 1
    assert error_line(FileWriteError("out/x.h5", "No space left on device", 28))[1] == 1
    msg, code = error_line(PermissionError(13, "Permission denied", "out/x.h5"))
    assert code == 1 and msg == "out/x.h5: Permission denied"


class _NotConverged:
    converged = False
    status = "max_iterations"
    message = "Newton did not converge in 50 iterations"

    def summary(self):
        return {"case": "BB", "U": 1.0, "status": self.status, "message": self.message}


def test_validate_exits_1_when_the_theory_does_not_converge(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(comparison.pipeline.validate, "solve_scene", lambda scene, spec=None, **kw: _NotConverged())
    rc = main(["validate", str(ROOT / "inputs" / "validate-bb-small.toml"), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()      # the progress lines, then the error
    assert rc == 1
    errors = [ln for ln in err if "error" in ln]
    assert len(errors) == 1 and errors[0] == err[-1] and err[-1].startswith("shearband validate: error: ")
    assert "did not converge" in err[-1] and "no DEM run started" in err[-1]
    assert not (tmp_path / "r" / "run").exists()


class _TwoLines(WorkError):
    def __str__(self):
        return "LAMMPS failed: ERROR: Lost atoms: original 360 current 359\n--- log tail ---\nrun 1000"


def test_a_multi_line_error_shows_its_first_line(monkeypatch, capsys):
    def fail(args):
        raise _TwoLines()

    monkeypatch.setattr("comparison.cli.theory.cmd_solve", fail)
    rc = main(["solve", "--case", "BB", "--U", "1"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "Lost atoms" in err


def test_no_import_circle_no_importlib():
    assert architecture.circles(architecture.import_graph()) == []
    assert architecture.importlib_uses() == []


def test_the_circle_finder_finds_a_circle(tmp_path):
    for pkg in architecture.PACKAGES:
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "comparison" / "a.py").write_text("def f():\n    from .b import g\n")
    (tmp_path / "comparison" / "b.py").write_text("from comparison.a import f\n")
    (tmp_path / "dem" / "c.py").write_text("import importlib\nfrom theory import x\n")
    assert architecture.circles(architecture.import_graph(tmp_path)) == [["comparison.a", "comparison.b"]]
    assert architecture.importlib_uses(tmp_path) == [str(Path("dem") / "c.py") + ":1"]


def test_the_architecture_page_names_every_module():
    """docs/architecture.md's module map names every module of the packages by its path."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = text.split("## Module map", 1)[1].split("```", 2)[1]
    missing = [str(path.relative_to(ROOT)) for path in architecture.modules().values()
               if path.name != "__init__.py" and str(path.relative_to(ROOT)) not in block]
    assert missing == [], f"docs/architecture.md's module map lacks {missing}"


def _threads_after_numpy(env_value):
    """The threads of a fresh `shearband` process once numpy has loaded (OpenBLAS starts its own)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    if env_value is not None:
        env["OPENBLAS_NUM_THREADS"] = env_value
    code = ("import os, comparison.cli.main, numpy; numpy.ones((64, 64)) @ numpy.ones((64, 64)); "
            "print(len(os.listdir('/proc/self/task')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    return int(r.stdout)


def test_the_command_runs_numpy_on_one_blas_thread_unless_asked():
    # OpenBLAS starts a thread per core at import; the command needs none of them (and `dem run`
    # shares the cores with the MPI ranks)
    assert _threads_after_numpy(None) == 1
    if (os.cpu_count() or 1) > 1:  # the user's setting is kept
        assert _threads_after_numpy("2") == 2


def test_bad_input_is_refused_before_the_solver_loads():
    # the solver's scipy import is most of a `solve` call's start-up: bad input is checked first
    code = ("import sys; from comparison.cli.main import main; "
            "rc = main(['solve', '--case', 'BB', '--U', '1', '--e', '0']); print(rc, 'scipy' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert r.stdout.split() == ["2", "False"], r.stdout + r.stderr
    assert "e: must lie in (0, 1]" in r.stderr and len(r.stderr.strip().splitlines()) == 1
