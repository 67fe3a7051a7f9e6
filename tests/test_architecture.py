"""The shape of the code, drawn from its syntax trees: no import circle among the modules of explorekit/
and plugins/, and no function longer than 80 lines there or in training/."""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

from conftest import REPO
from explorekit.engine import grid

MAX_FUNCTION_LINES = 80
PACKAGE_ROOTS = [REPO / "explorekit", *sorted(p for p in (REPO / "plugins").iterdir() if (p / "__init__.py").exists())]


def module_files(roots: list[Path]) -> dict[str, Path]:
    """Dotted module name → file, for every Python file of the packages ``roots``."""
    modules = {}
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            parts = path.relative_to(root.parent).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module → the modules among ``modules`` that it imports, wherever the import statement stands
    (top level, inside a function, or under ``TYPE_CHECKING``)."""
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
            else:
                continue
            graph[name].update(t for t in targets if t in modules and t != name)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as a path that returns to its first module, or None."""
    state: dict[str, str] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = "open"
        stack.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                return stack[stack.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def long_functions(roots: list[Path]) -> list[str]:
    """``path:line name (n lines)`` for every function or method longer than the limit under ``roots``."""
    found = []
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = node.end_lineno - node.lineno + 1
                    if lines > MAX_FUNCTION_LINES:
                        found.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({lines} lines)")
    return found


def test_the_cycle_finder_finds_a_circle_and_accepts_a_tree():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_no_import_circle_in_explorekit_and_plugins():
    graph = import_graph(module_files(PACKAGE_ROOTS))
    assert {"explorekit.runner", "explorekit.cli", "explorekit.experiments.jobs", "explorekit_strategies"} <= set(graph)
    assert "explorekit.utility" in graph["explorekit.runner"] and "explorekit.runner" in graph["explorekit.experiments.jobs"]
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_no_function_longer_than_80_lines():
    assert long_functions(PACKAGE_ROOTS + [REPO / "training"]) == []


def exits(path: Path) -> list[int]:
    """Lines of ``path`` that end the process: ``raise SystemExit``, ``sys.exit(...)`` or ``os._exit(...)``."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Raise) and node.exc is not None:
            target = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(target, ast.Name) and target.id == "SystemExit":
                lines.append(node.lineno)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in ("exit", "_exit"):
            if isinstance(node.func.value, ast.Name) and node.func.value.id in ("sys", "os"):
                lines.append(node.lineno)
    return lines


def test_only_the_cli_exits():
    assert exits(REPO / "explorekit" / "cli.py")
    offenders = {str(path.relative_to(REPO)): found for path in module_files(PACKAGE_ROOTS).values()
                 if path.name != "cli.py" and (found := exits(path))}
    assert offenders == {}



# Layers, bottom up: a module imports only from its own layer and those below. The CLI is above all.
LAYERS = {"engine": 0, "nn": 1, "core": 2, "experiments": 3, "cli": 4}
LEAVES = {"explorekit", "explorekit.moved", "explorekit.validation"}  # imported from anywhere, import nothing above


def layer(module: str) -> int:
    """The layer of a module of explorekit/ (``LEAVES`` at the bottom)."""
    if module in LEAVES:
        return -1
    part = module.split(".")[1]
    return LAYERS.get(part, LAYERS["core"])


def test_imports_run_one_way_from_the_cli_down_to_the_engine():
    graph = import_graph(module_files([REPO / "explorekit"]))
    assert {"explorekit.engine.grid", "explorekit.nn.model", "explorekit.experiments.jobs", "explorekit.runner"} <= set(graph)
    upward = sorted(f"{module} -> {target}" for module, targets in graph.items() for target in targets if layer(target) > layer(module))
    assert upward == []


def test_a_module_s_old_flat_path_loads_the_moved_module_with_a_warning():
    sys.modules.pop("explorekit.grid", None)  # an earlier import of the old path would hide the warning
    with pytest.warns(DeprecationWarning, match="explorekit.grid moved to explorekit.engine.grid"):
        old = importlib.import_module("explorekit.grid")
    assert old is grid
