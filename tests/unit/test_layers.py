"""The package's layers import one way, and nothing imports in a circle (docs/architecture.md,
"Layers"). Read from the source with ``ast``: every import counts, function-local ones too.

Layers, lowest first; a module may import its own layer and the ones below it:

    shared.model → shared.protocol → shared.strategies → shared.config → shared.bus
    → shared.results → shared.runtime → services → rowsim

and besides: one strategy's folder never imports another's; one service never imports another.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = [
    "shared.model",
    "shared.protocol",
    "shared.strategies",
    "shared.config",
    "shared.bus",
    "shared.results",
    "shared.runtime",
    "services",
    "rowsim",
]
PACKAGES = ("shared", "services", "rowsim")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts}


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports, anywhere in its source."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            # "from pkg import module" imports the module; "from module import name" the module
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def layer_of(name: str) -> int:
    for i, prefix in reversed(list(enumerate(LAYERS))):
        if name == prefix or name.startswith(prefix + "."):
            return i
    return -1  # the "shared" package itself


GRAPH = {name: imports_of(name, path, set(modules())) for name, path in modules().items()}


def test_every_module_is_in_a_layer():
    assert [m for m in GRAPH if layer_of(m) < 0 and m != "shared"] == []


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_imports_go_down_the_layers(name):
    upward = sorted(t for t in GRAPH[name] if t != "shared" and layer_of(t) > layer_of(name))
    assert upward == [], f"{name} ({LAYERS[layer_of(name)]}) imports from above: {upward}"


def _unit(name: str, package: str) -> str | None:
    """The strategy folder or service a module belongs to (``shared.strategies.rwa``), if any."""
    if not name.startswith(package + "."):
        return None
    head = name[len(package) + 1 :].split(".")[0]
    return f"{package}.{head}" if (ROOT / package.replace(".", "/") / head).is_dir() else None


@pytest.mark.parametrize("package", ["shared.strategies", "services"])
def test_strategies_and_services_stand_alone(package):
    crossing = sorted(
        (name, t)
        for name, targets in GRAPH.items()
        for t in targets
        if _unit(name, package) and _unit(t, package) and _unit(name, package) != _unit(t, package)
    )
    assert crossing == []


def test_no_import_cycle():
    """Tarjan's strongly connected components: every component is one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert cycles == []


def test_the_checker_sees_imports(tmp_path):
    """The parser finds absolute, relative, from-package and function-local imports."""
    src = tmp_path / "m.py"
    src.write_text("import shared.model.geometry\ndef f():\n    from ..protocol import messages\n")
    known = {"shared.model.geometry", "shared.protocol.messages", "shared.protocol", "shared.model.m"}
    assert imports_of("shared.model.m", src, known) == {"shared.model.geometry", "shared.protocol.messages"}
