"""The import graph of ``src/flexwing``, built from the source with ``ast`` (docs/architecture.md).

Every ``import flexwing.x`` and ``from flexwing.x import y`` counts, absolute or relative, at
module level or inside a function (a lazy import still ties the two modules together), so:

- no module cycle anywhere: a cycle is reported as the chain of modules that closes it;
- nothing outside ``flexwing.cli`` imports the command line (``flexwing.__main__``, the
  ``python -m flexwing`` entry point, is the one exception, as ``pyproject``'s script is);
- the layers: a folder imports only the folders below it (``LAYERS``);
- every ``flexwing`` import names a module or package that exists (a moved module is caught
  here, not by the first user whose command imports it lazily).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "flexwing"

# What each folder (or top-level module) of flexwing may import, besides itself and the shared
# base (errors, limits, checks: they import nothing else). The order is the data flow of
# docs/architecture.md: a case becomes an Aircraft (model, cases), the solvers work on it
# (structure, aero), coupling joins them, linear builds the state space, analysis reads
# stability off it, plot and io present results, sweep repeats analyses and cli drives it all.
BASE = {"errors", "limits", "checks", "threads", "progress", "interrupt", "written"}
# fmt: off
LAYERS: dict[str, set[str]] = {
    "errors": set(),
    "limits": set(),
    "checks": set(),
    "threads": set(),
    "progress": set(),
    "interrupt": set(),
    "written": set(),
    "model": set(),
    "cases": {"model"},
    "run": {"io"},
    "structure": {"model", "io", "run"},
    "aero": {"model", "structure"},
    "coupling": {"model", "structure", "aero", "io", "run"},
    "linear": {"model", "structure", "aero", "coupling"},
    "analysis": {"model", "structure", "aero", "coupling", "linear"},
    "plot": {"model", "structure", "aero", "analysis"},
    "control": {"model", "structure", "aero", "coupling", "linear", "analysis"},
    "io": {"__init__", "model", "structure", "aero", "plot", "run"},  # __init__: __version__
    "sweep": {"__init__", "model", "cases", "structure", "aero", "coupling", "linear",
              "analysis", "io", "plot"},
    "cli": {"model", "cases", "structure", "aero", "coupling", "linear", "analysis", "io",
            "plot", "sweep", "run", "control"},
    "__init__": {"model", "cases", "structure"},  # the Python API: flexwing.modal, .static
    "__main__": {"cli"},
}
# fmt: on
# the rules docs/architecture.md states for the lower folders, checked on their own
NEVER = {
    "structure": {"coupling", "analysis", "linear", "cli", "sweep"},
    "aero": {"coupling", "analysis", "linear", "cli", "sweep"},
    "io": {"cli", "analysis", "sweep"},
    "analysis": {"cli", "sweep", "plot", "io"},
}
# Imports against the layers that the code has today, each to be removed by moving the module
# it names to the layer its users sit in (docs/architecture.md, "Known exceptions"). The list
# only shrinks: a new upward import fails test_layers, a removed one fails
# test_known_exceptions_still_exist until it is struck from here.
KNOWN_UPWARD: set[tuple[str, str]] = set()


def module_name(path: Path) -> str:
    """flexwing/a/b.py -> flexwing.a.b; flexwing/a/__init__.py -> flexwing.a."""
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_of(module: str, path: Path) -> str:
    """The package a relative import in ``module`` starts from."""
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def imported_names(tree: ast.AST, module: str, path: Path) -> Iterator[tuple[str, int]]:
    """(dotted name, line) of every flexwing module or attribute named by an import, anywhere
    in the file; ``from P import x`` gives P.x (resolved to P when P.x is not a module)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_of(module, path)
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                start = f"{base}.{node.module}" if node.module else base
            else:
                start = node.module or ""
            for alias in node.names:
                yield (start if alias.name == "*" else f"{start}.{alias.name}"), node.lineno


def build_graph() -> tuple[dict[str, dict[str, int]], list[str]]:
    """{module: {imported module: first line}} over src/flexwing, and the imports that name
    no flexwing module at all."""
    files = {module_name(p): p for p in sorted((SRC / PACKAGE).rglob("*.py"))}
    graph: dict[str, dict[str, int]] = {m: {} for m in files}
    missing = []
    for module, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for name, line in imported_names(tree, module, path):
            if name != PACKAGE and not name.startswith(PACKAGE + "."):
                continue
            target = name if name in files else name.rpartition(".")[0]
            if target not in files:
                missing.append(f"{module}:{line} imports {name}")
                continue
            if target != module:
                graph[module].setdefault(target, line)
    return graph, missing


def find_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle (a -> b -> ... -> a) for each strongly connected group of modules (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [cycle_through(graph, set(g), g[0]) for g in groups]


def cycle_through(graph: dict[str, dict[str, int]], group: set[str], start: str) -> list[str]:
    """The shortest chain of imports inside ``group`` from ``start`` back to it."""
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w == start:
                    return paths[v] + [start]
                if w in group and w not in paths:
                    paths[w] = paths[v] + [w]
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")  # pragma: no cover


def layer(module: str) -> str:
    """flexwing.coupling.trim -> coupling; flexwing.sweep -> sweep; flexwing -> __init__."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def describe(graph: dict[str, dict[str, int]], cycle: list[str]) -> str:
    return (
        " -> ".join(f"{a} (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:], strict=False))
        + f" -> {cycle[-1]}"
    )


GRAPH, MISSING = build_graph()


def test_the_graph_covers_the_package():
    """The walk sees every folder, and lazy imports inside functions count."""
    assert {layer(m) for m in GRAPH} >= {"structure", "aero", "coupling", "analysis", "cli"}
    assert "flexwing.cli.core" in GRAPH["flexwing.cli.flutter"]
    tree = ast.parse("def f():\n    from .core import friendly\n    import flexwing.io.atomic\n")
    path = SRC / PACKAGE / "cli" / "modes.py"
    names = [n for n, _ in imported_names(tree, "flexwing.cli.modes", path)]
    assert names == ["flexwing.cli.core.friendly", "flexwing.io.atomic"]


def test_find_cycles_reports_the_chain():
    graph = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3}, "d": {"a": 4}}
    assert find_cycles(graph) == [["a", "b", "c", "a"]]
    assert find_cycles({"a": {"b": 1}, "b": {}}) == []


def test_every_flexwing_import_names_a_module():
    assert not MISSING, "imports of flexwing modules that do not exist:\n" + "\n".join(MISSING)


def test_no_import_cycle():
    cycles = find_cycles(GRAPH)
    assert not cycles, "import cycles:\n" + "\n".join(describe(GRAPH, c) for c in cycles)


def test_nothing_outside_cli_imports_it():
    bad = [
        f"{m}:{line} imports {t}"
        for m, targets in GRAPH.items()
        for t, line in targets.items()
        if layer(t) == "cli" and layer(m) not in ("cli", "__main__")
    ]
    assert not bad, "flexwing.cli imported from outside it:\n" + "\n".join(bad)


@pytest.mark.parametrize("folder", sorted(LAYERS))
def test_layers(folder):
    """A folder imports only what LAYERS allows it (and the shared base)."""
    allowed = LAYERS[folder] | BASE | {folder}
    bad = [
        f"{m}:{line} imports {t}"
        for m, targets in GRAPH.items()
        if layer(m) == folder
        for t, line in targets.items()
        if layer(t) not in allowed and (folder, t) not in KNOWN_UPWARD
    ]
    assert not bad, f"{folder} imports beyond {sorted(allowed)}:\n" + "\n".join(bad)


@pytest.mark.parametrize("folder", sorted(NEVER))
def test_lower_layers_never_import_the_upper_ones(folder):
    assert not NEVER[folder] & LAYERS[folder], "LAYERS and NEVER disagree"
    bad = [
        f"{m}:{line} imports {t}"
        for m, targets in GRAPH.items()
        if layer(m) == folder
        for t, line in targets.items()
        if layer(t) in NEVER[folder] and (folder, t) not in KNOWN_UPWARD
    ]
    assert not bad, "\n".join(bad)


def test_every_layer_is_listed():
    """A new folder gets its line in LAYERS (and docs/architecture.md) when it is added."""
    assert {layer(m) for m in GRAPH} <= set(LAYERS)


def test_known_exceptions_still_exist():
    """Each entry of KNOWN_UPWARD is an import the code still has (strike it once moved)."""
    gone = sorted(
        (folder, t)
        for folder, t in KNOWN_UPWARD
        if not any(layer(m) == folder and t in targets for m, targets in GRAPH.items())
    )
    assert not gone, f"no longer imported, remove from KNOWN_UPWARD: {gone}"


# Cross-module imports of a private (leading underscore) name, as "importer imports module._name":
# a name another module uses is part of its interface and drops the underscore. Only shrinks.
# (Tests under tests/ may still reach private names; only src/flexwing is policed.)
KNOWN_PRIVATE_IMPORTS: set[str] = set()


def is_private(name: str) -> bool:
    """flexwing.a.b._c names a private attribute or module (a dunder like __version__ not)."""
    last = name.rpartition(".")[2]
    return name.startswith(PACKAGE + ".") and last.startswith("_") and not last.startswith("__")


def private_imports() -> set[str]:
    """Every ``from flexwing.x import _name`` (absolute or relative, anywhere) in src/flexwing."""
    found = set()
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        module = module_name(path)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        found |= {
            f"{module} imports {n}" for n, _ in imported_names(tree, module, path) if is_private(n)
        }
    return found


def test_no_module_imports_a_private_name_of_another():
    tree = ast.parse(
        "from .element_kernels import _cross, gather\nfrom flexwing import __version__\n"
    )
    path = SRC / PACKAGE / "structure" / "frame_kernels.py"
    names = [n for n, _ in imported_names(tree, "flexwing.structure.frame_kernels", path)]
    assert [is_private(n) for n in names] == [True, False, False]
    found = private_imports()
    assert not found - KNOWN_PRIVATE_IMPORTS, "private names imported across modules (drop the "
    "underscore where defined):\n" + "\n".join(sorted(found - KNOWN_PRIVATE_IMPORTS))
    assert not KNOWN_PRIVATE_IMPORTS - found, "no longer imported, remove from the allow-list"
