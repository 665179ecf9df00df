"""The shape of the code: import circles, importlib, module lengths.

    python benchmarks/architecture.py          # prints each measure; exit 1 if one fails

* import circles among the modules of theory/, dem/ and comparison/, counting every import
  (at the top of a module or inside a function): a circle is a set of modules that import one
  another round a loop;
* ``importlib`` used to import (``import_module``, ``importlib.util``, ``__import__``) in the
  project's own code; ``importlib.metadata``, which reads installed distributions' versions for
  the provenance of results files and imports nothing, is not counted;
* modules longer than ``MAX_LINES`` lines;
* the layers: each module belongs to one layer (``LAYERS``, first match of its dotted name) and
  imports only modules of its own layer or of the layers below it. From the bottom: the kit
  (theory/kit: errors, files, number formatting, provenance, the scene, command-line pieces); the
  physics (theory) and the DEM engine (dem, without its cases); the DEM cases (dem/bb, dem/ss) and
  their registry (dem/cases.py); the measurement (comparison/measure); the comparison cases
  (comparison/bb, comparison/ss); the pipeline (comparison/pipeline); the command line
  (comparison/cli) and the package facade;
* the wings: a case's modules (``WINGS``) never import another case's, in dem/ or in comparison/,
  and the DEM engine never imports a case (it receives one: :class:`dem.case.Case`);
* imports of the project's own modules sit at the top of a module, not inside a function.

``tests/test_architecture.py`` asserts the same.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("theory", "dem", "comparison")
MAX_LINES = 600

#: (layer, rank, prefixes): a module's layer is that of the first prefix its dotted name starts
#: with (``=name``: that module alone, the package facade ``dem``); a module may import modules of
#: its own rank or below. The physics and the DEM engine
#: share a rank but not each other (``APART``).
LAYERS = (
    ("kit", 0, ("theory.kit",)),
    ("dem cases", 2, ("dem.bb", "dem.ss", "dem.cases", "=dem")),
    ("dem engine", 1, ("dem",)),
    ("physics", 1, ("theory",)),
    ("measurement", 3, ("comparison.measure",)),
    ("comparison cases", 4, ("comparison.bb", "comparison.ss")),
    ("pipeline", 5, ("comparison.pipeline",)),
    ("command line", 6, ("comparison.cli", "comparison")),
)
#: Layers of one rank that never import each other.
APART = {("dem engine", "physics"), ("physics", "dem engine")}
#: The case wings: the modules under one prefix never import those under another of its group.
WINGS = (("dem.bb", "dem.ss"), ("comparison.bb", "comparison.ss"))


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


def _package(name: str, path: Path) -> list[str]:
    """The dotted parts of the package a module's relative imports start from."""
    return name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]


def imported(node: ast.AST, package: list[str]) -> list[tuple[str, str]] | None:
    """What an import statement names, as (module, name) pairs, a relative module made absolute
    from ``package`` (:func:`_package`): ``import a.b`` gives ("a.b", ""), ``from m import x``
    ("m", "x"); None for a node that is no import."""
    if isinstance(node, ast.Import):
        return [(a.name, "") for a in node.names]
    if isinstance(node, ast.ImportFrom):
        mod = node.module or ""
        if node.level:
            mod = ".".join(package[: len(package) - node.level + 1] + ([mod] if mod else []))
        return [(mod, a.name) for a in node.names]
    return None


def imports(name: str, path: Path, known: dict) -> set[str]:
    """The project modules that ``name`` imports anywhere in its file."""
    tree = ast.parse(path.read_text(), str(path))
    package = _package(name, path)
    found = set()
    for node in ast.walk(tree):
        for mod, attr in imported(node, package) or ():
            t = f"{mod}.{attr}" if attr and f"{mod}.{attr}" in known else mod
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


def _under(name: str, prefix: str) -> bool:
    """Whether a dotted name lies under ``prefix`` (``=name``: that module only)."""
    if prefix.startswith("="):
        return name == prefix[1:]
    return name == prefix or name.startswith(prefix + ".")


def layer(name: str) -> tuple[str, int]:
    """The (layer, rank) of a dotted module name."""
    for lay, rank, prefixes in LAYERS:
        if any(_under(name, p) for p in prefixes):
            return lay, rank
    raise ValueError(f"{name} is in no layer of LAYERS")


def _wing(name: str) -> tuple[int, str] | None:
    for g, group in enumerate(WINGS):
        for prefix in group:
            if _under(name, prefix):
                return g, prefix
    return None


def layer_breaks(graph: dict[str, set[str]]) -> list[str]:
    """Each import that runs up the layers, across a wing, or from the DEM engine into a case."""
    out = []
    for a in sorted(graph):
        (la, ra), wa = layer(a), _wing(a)
        for b in sorted(graph[a]):
            (lb, rb), wb = layer(b), _wing(b)
            if rb > ra or (la, lb) in APART:
                out.append(f"{a} ({la}) imports {b} ({lb})")
            elif wa and wb and wa[0] == wb[0] and wa[1] != wb[1]:
                out.append(f"{a} imports {b}: the wings {wa[1]} and {wb[1]} never import each other")
    return out


def inner_imports(root: Path = ROOT) -> list[str]:
    """file:line of each import of a project module inside a function, but for the lazy
    ``__getattr__`` of a package's ``__init__`` (its facade: ``import theory.kit.scene`` must not
    load the solver, nor ``import comparison`` MDAnalysis)."""
    known = modules(root)
    out = []
    for name, path in known.items():
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            if path.name == "__init__.py" and fn.name == "__getattr__" and fn in tree.body:
                continue
            for node in ast.walk(fn):
                named = imported(node, _package(name, path))
                if named and any(mod.split(".")[0] in PACKAGES for mod, _ in named):
                    out.append(f"{path.relative_to(root)}:{node.lineno}")
    return sorted(set(out))


def main() -> int:
    graph = import_graph()
    cyc = circles(graph)
    imp = importlib_uses()
    long = long_modules()
    breaks = layer_breaks(graph)
    inner = inner_imports()
    print(f"modules: {len(modules())} in {', '.join(PACKAGES)}")
    print(f"import circles: {len(cyc)}" + "".join(f"\n  {' <-> '.join(c)}" for c in cyc))
    print(f"importlib uses: {len(imp)}" + "".join(f"\n  {u}" for u in imp))
    print(f"modules over {MAX_LINES} lines: {len(long)}" + "".join(f"\n  {p}: {n}" for p, n in long))
    print(f"imports against the layers or wings: {len(breaks)}" + "".join(f"\n  {b}" for b in breaks))
    print(f"project imports inside functions: {len(inner)}" + "".join(f"\n  {u}" for u in inner))
    return 1 if (cyc or imp or long or breaks or inner) else 0


if __name__ == "__main__":
    sys.exit(main())
