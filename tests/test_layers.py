"""qpik's layers, read from its source: no import cycles, the library imports nothing from
the application code above it (the demos, and above them the command line), and the
abstract QP backend knows no concrete backend.

The graph is read with :mod:`ast` from every file of the package, so an import inside a
function or under ``TYPE_CHECKING`` counts as much as one at the top: hiding a cycle in a
function does not hide it from here."""

from __future__ import annotations

import ast
import graphlib
import itertools
from collections.abc import Iterator, Mapping, Set
from pathlib import Path

import qpik
from qpik.solvers import BACKENDS

PACKAGE = Path(qpik.__file__).parent
LAYERS = ("qpik.demos", "qpik.cli")  # above the library, each above the one before
ABSTRACT_BACKEND = "qpik.solvers.base"

Graph = Mapping[str, frozenset[str]]


def _module(path: Path) -> str:
    parts = ("qpik", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _imported(
    node: ast.Import | ast.ImportFrom, module: str, package: bool, modules: Set[str]
) -> Iterator[str]:
    """The modules an import statement names: for ``from a import b``, ``a.b`` when that is
    a module, else ``a``. (Python imports the packages above a module too, but that is no
    dependency on their code.)"""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names)
        return
    base = module if package else module.rpartition(".")[0]
    for _ in range(node.level - 1):  # from .. import x
        base = base.rpartition(".")[0]
    source = ".".join(part for part in (base if node.level else "", node.module or "") if part)
    for alias in node.names:
        name = f"{source}.{alias.name}"
        yield name if name in modules else source


def _imports(source: str, module: str, package: bool, modules: Set[str]) -> set[str]:
    """The modules the source of ``module`` imports, wherever the import statement is."""
    return {
        name
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.Import | ast.ImportFrom)
        for name in _imported(node, module, package, modules)
    }


def _graph() -> Graph:
    """Module -> the qpik modules it imports (anywhere in its file)."""
    files = {_module(path): path for path in PACKAGE.rglob("*.py")}
    graph = {}
    for module, path in files.items():
        names = _imports(path.read_text(encoding="utf-8"), module, _is_package(path), files.keys())
        graph[module] = frozenset(name for name in names if name in files and name != module)
    return graph


GRAPH = _graph()


def _cycle(graph: Graph) -> list[str] | None:
    """A cycle of imports, each module importing the next, or None."""
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as error:  # (listed dependency first)
        return list(reversed(error.args[1]))
    return None


def _reachable(graph: Graph, start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for name in graph[todo.pop()] - seen:
            seen.add(name)
            todo.append(name)
    return seen


def _layer(module: str) -> int:
    """0 for the library, then 1, 2, ... for the packages of LAYERS."""
    above = [k for k, layer in enumerate(LAYERS, 1) if module == layer or module.startswith(layer + ".")]
    return above[0] if above else 0


_HIDDEN = """
from typing import TYPE_CHECKING
from . import sibling
from ..tasks import base
if TYPE_CHECKING:
    from qpik.robot import Robot
def late():
    import qpik.compiled
"""


def test_the_walk_sees_imports_wherever_they_are() -> None:
    """Not vacuous: relative imports, imports under ``TYPE_CHECKING`` and inside functions
    are all read, and every file of the package is a node."""
    modules = {"qpik.solvers.sibling", "qpik.tasks.base", "qpik.robot", "qpik.compiled"}
    names = _imports(_HIDDEN, "qpik.solvers.daqp_solver", False, modules)
    assert modules <= names
    assert len(GRAPH) == len(list(PACKAGE.rglob("*.py")))
    assert "qpik.solvers" in GRAPH["qpik.controller"]


def test_the_cycle_finder_finds_a_cycle_in_its_direction() -> None:
    graph = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset()}
    assert _cycle(graph) is None
    cyclic = {**graph, "c": frozenset({"a"})}
    cycle = _cycle(cyclic)
    assert cycle and cycle[0] == cycle[-1] and set(cycle) == {"a", "b", "c"}
    assert all(after in cyclic[module] for module, after in itertools.pairwise(cycle))  # imports the next


def test_no_import_cycles() -> None:
    cycle = _cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or ())


def test_no_layer_imports_one_above_it() -> None:
    """The library imports nothing from the demos or the CLI, the demos nothing from the CLI."""
    upward = [
        f"{module} imports {name}"
        for module in sorted(GRAPH)
        for name in sorted(GRAPH[module])
        if _layer(name) > _layer(module)
    ]
    assert not upward, "; ".join(upward) + " (the library < qpik.demos < qpik.cli)"
    assert {_layer(module) for module in GRAPH} == {0, 1, 2}  # each layer has modules


def test_the_abstract_backend_knows_no_concrete_backend() -> None:
    """Neither through its imports (direct or not) nor by a name in its code: the referee
    that confirms a failure is injected by the registry (qpik.solvers)."""
    reached = _reachable(GRAPH, ABSTRACT_BACKEND)
    backends = sorted(name for name in reached - {ABSTRACT_BACKEND} if name.startswith("qpik.solvers"))
    assert not backends, f"{ABSTRACT_BACKEND} reaches {', '.join(backends)}"
    tree = ast.parse((PACKAGE / "solvers" / "base.py").read_text(encoding="utf-8"))
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
    }
    strings = [
        node.value.lower()
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings
    ]
    named = sorted({backend for backend in BACKENDS for text in strings if backend in text})
    assert not named, f"{ABSTRACT_BACKEND} names the backends {', '.join(named)} in its code"
