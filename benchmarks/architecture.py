"""The shape of the code: import circles, importlib, module lengths.

    python benchmarks/architecture.py          # prints each measure; exit 1 if one fails

* import circles among the modules of theory/, dem/ and comparison/, counting every import
  (at the top of a module or inside a function): a circle is a set of modules that import one
  another round a loop;
* ``importlib`` used to import (``import_module``, ``importlib.util``, ``__import__``) in the
  project's own code; ``importlib.metadata``, which reads installed distributions' versions for
  the provenance of results files and imports nothing, is not counted;
* modules longer than ``MAX_LINES`` lines.

``tests/test_architecture.py`` asserts the same.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("theory", "dem", "comparison")
MAX_LINES = 600


def modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted name -> file of every module of the project's packages."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def imports(name: str, path: Path, known: dict) -> set[str]:
    """The project modules that ``name`` imports anywhere in its file."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                mod = ".".join(base[: len(base) - node.level + 1] + ([mod] if mod else []))
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:          # a name inside a module: the module
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected sets of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    known = modules(root)
    return {n: imports(n, p, known) for n, p in known.items()}


def importlib_uses(root: Path = ROOT) -> list[str]:
    out = []
    for name, path in modules(root).items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Name) and node.id == "__import__":
                names = ["__import__"]
            else:
                continue
            if any(n == "__import__" or (n.split(".")[0] == "importlib" and n != "importlib.metadata")
                   for n in names):
                out.append(f"{path.relative_to(root)}:{node.lineno}")
    return out


def long_modules(root: Path = ROOT, limit: int = MAX_LINES) -> list[tuple[str, int]]:
    out = []
    for path in modules(root).values():
        n = len(path.read_text().splitlines())
        if n > limit:
            out.append((str(path.relative_to(root)), n))
    return out


def main() -> int:
    cyc = circles(import_graph())
    imp = importlib_uses()
    long = long_modules()
    print(f"modules: {len(modules())} in {', '.join(PACKAGES)}")
    print(f"import circles: {len(cyc)}" + "".join(f"\n  {' <-> '.join(c)}" for c in cyc))
    print(f"importlib uses: {len(imp)}" + "".join(f"\n  {u}" for u in imp))
    print(f"modules over {MAX_LINES} lines: {len(long)}" + "".join(f"\n  {p}: {n}" for p, n in long))
    return 1 if (cyc or imp or long) else 0


if __name__ == "__main__":
    sys.exit(main())
