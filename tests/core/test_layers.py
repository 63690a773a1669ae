"""The layers of docs/DESIGN.md, held by walking every import (those inside functions included):
each layer imports only the layers below it, and no module imports itself back through others."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = {
    "base": 0,
    "vehicles": 1,
    "world": 2,
    "planning": 3, "trajectory": 3, "flight": 3,
    "mission": 4,
    "team": 5,
    "export": 6, "batch": 6, "scene": 6,
    "cli": 7,
}
"""qnav_core's packages by height: a module may import its own package and lower ones only."""
ROOT_FILES = {"__init__"}
"""Modules of qnav_core itself: the version and the documented short paths, imported by all."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(package: str) -> dict[str, Path]:
    return {module_name(p): p for p in sorted((ROOT / package).rglob("*.py"))}


def resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node but those under ``if TYPE_CHECKING:``: imports for annotations only, which
    never run (so they make no cycle and cross no layer at run time)."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) \
                and node.test.id == "TYPE_CHECKING":
            skipped |= {id(n) for child in node.body for n in ast.walk(child)}
    return [node for node in ast.walk(tree) if id(node) not in skipped]


def imports_of(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """Every module of ``known`` that ``name`` imports at run time, with the packages a Python
    import runs on the way (``from a.b import c`` runs ``a/__init__`` and ``a/b/__init__``)."""
    targets = set()
    for node in runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            module = resolve(name, path.name == "__init__.py", node)
            for alias in node.names:
                full = f"{module}.{alias.name}"
                targets.add(full if full in known else module)
    found = set()
    for target in targets:
        parts = target.split(".")
        for i in range(1, len(parts) + 1):
            prefix = ".".join(parts[:i])
            if prefix in known and not name.startswith(prefix + ".") and prefix != name:
                found.add(prefix)
    return found


def graph(package: str) -> dict[str, set[str]]:
    known = modules("qnav_core") | modules("blender_addon")
    return {name: imports_of(name, path, known) for name, path in modules(package).items()}


def height(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "qnav_core" or len(parts) == 1 or parts[1] in ROOT_FILES:
        return None
    return LAYERS[parts[1]]


def test_every_package_of_the_core_has_a_layer():
    packages = {p.name for p in (ROOT / "qnav_core").iterdir()
                if p.is_dir() and (p / "__init__.py").is_file()}
    assert packages == set(LAYERS)
    assert {p.stem for p in (ROOT / "qnav_core").glob("*.py")} == ROOT_FILES


def test_at_most_twelve_top_level_entries():
    entries = [p.name for p in (ROOT / "qnav_core").iterdir()
               if p.name not in {"__init__.py", "__pycache__"}]
    assert len(entries) <= 12, sorted(entries)


def test_no_layer_imports_upward_or_sideways():
    offenders = []
    for importer, targets in graph("qnav_core").items():
        own = height(importer)
        for target in targets:
            other = height(target)
            same_package = target.split(".")[1] == importer.split(".")[1]
            if own is None and other is not None:
                offenders.append(f"{importer} -> {target}")
            elif other is not None and own is not None and not same_package and other >= own:
                offenders.append(f"{importer} -> {target}")
    assert offenders == []


def test_the_core_never_imports_the_add_on():
    assert [(a, b) for a, targets in graph("qnav_core").items() for b in targets
            if b.startswith("blender_addon")] == []


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan's algorithm), or a
    module that imports itself."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in edges.get(node, ()):
            if nxt not in edges:
                continue
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1 or node in edges.get(node, ()):
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return found


def test_imports_for_annotations_only_are_not_counted():
    tree = ast.parse("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import a\nimport b\n")
    names = [a.name for n in runtime_nodes(tree) if isinstance(n, ast.Import) for a in n.names]
    assert names == ["b"]


def test_cycle_finder_finds_a_known_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("package", ["qnav_core", "blender_addon"])
def test_no_import_cycles(package):
    assert cycles(graph(package)) == []


def test_no_function_is_over_sixty_lines():
    """A function past 60 lines is split by what its parts do (the issue's bound, beside ruff's
    complexity limits in pyproject.toml)."""
    long = []
    for package in ("qnav_core", "blender_addon"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = node.end_lineno - node.lineno + 1
                    if lines > 60:
                        long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} {lines}")
    assert long == []
