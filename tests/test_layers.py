"""The core's dependency order: no import cycles, and no layer importing a layer above it.

Units are the core's top-level modules and subpackages. Both module-level imports and imports inside functions
(lazy ones) count: a lazy import still makes the lower layer depend on the upper one.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import prefgrasp_core

ROOT = Path(prefgrasp_core.__file__).resolve().parent

#: lowest first; a unit may import its own layer and the layers below
LAYERS = (
    ("errors", "validation"),
    ("interfaces", "hookspecs"),
    ("registry", "known_plugins", "component_spec", "config", "plugins", "builtins"),
    ("gp", "active", "policies"),
    ("components", "runs", "evaluation"),
    ("learner", "loop"),
    ("experiment", "plots"),
    ("cli", "testing", "__init__"),
)
LEVEL = {unit: i for i, units in enumerate(LAYERS) for unit in units}


def _module_name(path: Path) -> str:
    parts = ["prefgrasp_core", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def import_graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(every import, module-level imports only) between the core's modules."""
    modules = {_module_name(p): p for p in ROOT.rglob("*.py")}
    every, top = defaultdict(set), defaultdict(set)
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        module_level = {id(node) for node in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([node.module] if node.module else []))
                subs = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in modules]
                targets = subs if subs else [base]
            elif isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                continue
            for target in targets:
                if target in modules and target != name:
                    every[name].add(target)
                    if id(node) in module_level:
                        top[name].add(target)
    return every, top


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index, low, stack, on_stack, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def test_every_unit_has_a_layer():
    units = {_unit(_module_name(p)) for p in ROOT.rglob("*.py")}
    assert units <= set(LEVEL), f"give these units a layer in LAYERS: {sorted(units - set(LEVEL))}"


def test_no_module_level_import_cycles():
    _, top = import_graph()
    assert _cycles(top) == []


def test_no_layer_imports_a_layer_above_it():
    every, _ = import_graph()
    upward = sorted(f"{a} -> {b}" for a, targets in every.items() for b in targets if LEVEL[_unit(b)] > LEVEL[_unit(a)])
    assert upward == [], "imports against the dependency order:\n" + "\n".join(upward)


def test_the_core_imports_no_plugin():
    """The core knows nothing about grasping, backends or tasks: it imports no plugin distribution."""
    offenders = []
    for path in ROOT.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else ([node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            )
            offenders += [
                f"{path.relative_to(ROOT)}: {n}"
                for n in names
                if n.startswith("prefgrasp_") and not n.startswith("prefgrasp_core")
            ]
    assert offenders == []
