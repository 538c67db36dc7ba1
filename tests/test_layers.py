"""The package's layers (docs/architecture.md): each folder imports only the layers below it, and no module
imports itself back through others, counting imports inside functions (not those only for type checkers)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "inspo_bench"
BASE = {"core"}
# What each layer may import besides itself; tasks, policies and steer see none of each other.
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "store": BASE,
    "tasks": BASE | {"store"},
    "policies": BASE | {"store"},
    "steer": BASE | {"store"},
    "engine": BASE | {"store", "tasks", "policies", "steer"},
    "training": BASE | {"store", "tasks", "policies", "steer", "engine"},
    "analysis": BASE | {"store", "tasks", "policies", "steer", "engine", "training"},
    "report": BASE | {"store", "tasks", "policies", "steer", "training", "analysis"},
    "envs": BASE | {"store", "tasks", "policies", "steer", "engine"},
    "cli": {"core", "store", "tasks", "policies", "steer", "engine", "training", "analysis", "report", "envs"},
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def _resolve(name: str) -> str:
    while name not in MODULES and "." in name:
        name = name.rpartition(".")[0]
    return name


def _runtime_nodes(tree: ast.AST) -> Iterator[ast.AST]:
    """Every node, leaving out `if TYPE_CHECKING:` blocks (imports a type checker alone reads)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            yield from (n for stmt in node.orelse for n in [stmt, *_runtime_nodes(stmt)])
            continue
        yield node
        yield from _runtime_nodes(node)


def imports(module: str) -> set[str]:
    found = set()
    for node in _runtime_nodes(ast.parse(MODULES[module].read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("inspo_bench"):
            found |= {_resolve(f"{node.module}.{alias.name}") for alias in node.names}
        elif isinstance(node, ast.Import):
            found |= {_resolve(alias.name) for alias in node.names if alias.name.startswith("inspo_bench")}
    return found - {module, "inspo_bench"}  # the package root holds only __version__


def layer(module: str) -> str:
    return module.split(".")[1] if module.count(".") else "inspo_bench"


def test_every_module_sits_in_a_layer_folder() -> None:
    loose = sorted(m for m in MODULES if m.count(".") == 1 and layer(m) not in ALLOWED)
    assert not loose, f"modules outside the layer folders: {loose}"


def test_each_layer_imports_only_the_layers_below_it() -> None:
    wrong = [f"{m} -> {t}" for m in sorted(MODULES) if m != "inspo_bench" for t in sorted(imports(m))
             if layer(t) != layer(m) and layer(t) not in ALLOWED[layer(m)]]
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_import_cycle() -> None:
    graph = {m: imports(m) for m in MODULES}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        state[node] = 2
        path.pop()
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            raise AssertionError("import cycle: " + " -> ".join(cycle))


def test_optional_members_are_asked_by_protocol_not_probed() -> None:
    """Capabilities are declared (core/task.py's small protocols, core/steerer.py's traits) and asked with
    isinstance; attribute probes stay few, outside the plug-in loader and the conformance checks."""
    probes = [f"{m}:{n.lineno}" for m, path in MODULES.items() if not m.endswith(("plugins", "conformance"))
              for n in ast.walk(ast.parse(path.read_text()))
              if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("hasattr", "getattr")]
    assert len(probes) <= 15, probes


def test_modules_and_functions_stay_small() -> None:
    """No module over 400 lines, no function body over 60 (docstring aside)."""
    big = [f"{m}: {n}" for m, path in MODULES.items() if (n := len(path.read_text().splitlines())) > 400]
    long = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                body = node.body[1:] if ast.get_docstring(node) and len(node.body) > 1 else node.body
                if (n := node.end_lineno - body[0].lineno + 1) > 60:
                    long.append(f"{m}.{node.name}: {n}")
    assert not big and not long, (big, long)
