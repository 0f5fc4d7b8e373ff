"""The house rules of docs/architecture.md, checked on the source: no import cycles, and imports
point down the layers (actions/errors -> sim -> policies, rl, reasoning -> hybrid -> bench, ros -> cli).

Every import counts, including the ones inside functions: a lazy import hides a dependency from
the reader, not from the layering.
"""

from __future__ import annotations

import ast
from pathlib import Path

import huma

ROOT = Path(huma.__file__).resolve().parent
LAYERS = {"actions": 0, "errors": 0, "sim": 1, "policies": 2, "rl": 2, "reasoning": 2, "hybrid": 3,
          "bench": 4, "ros": 4, "cli": 5}
# imports that run from a lower layer to a higher one on purpose (at most 3 may ever be listed)
ALLOWED_UPWARD: set[tuple[str, str]] = set()


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    # assets/ is data: its .py files are the processor copied into model directories for servers
    modules = {module_name(p): p for p in ROOT.rglob("*.py") if p.relative_to(ROOT).parts[0] != "assets"}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + [base]).strip(".")
                targets.add(base)
                targets.update(f"{base}.{alias.name}" for alias in node.names)  # `from pkg import module`
        resolved = set()
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target.startswith("huma.") and target != name:
                resolved.add(target)
        graph[name] = resolved
    return graph


def layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_every_package_has_a_layer():
    packages = {m.split(".")[1] for m in import_graph() if m.count(".") >= 1}
    assert packages <= set(LAYERS), f"packages without a layer: {sorted(packages - set(LAYERS))}"


def test_there_is_no_import_cycle():
    assert cycles(import_graph()) == []


def test_imports_point_down_the_layers():
    upward = {(m, d) for m, deps in import_graph().items() for d in deps
              if layer(m) is not None and layer(d) is not None and layer(d) > layer(m)}
    assert len(ALLOWED_UPWARD) <= 3
    assert upward <= ALLOWED_UPWARD, f"imports against the layer order: {sorted(upward - ALLOWED_UPWARD)}"


def test_the_top_level_package_imports_nothing_heavy():
    assert {d.split(".")[1] for d in import_graph()["huma"]} <= {"actions", "errors"}


def test_the_checker_sees_cycles_and_upward_imports():
    assert cycles({"huma.a": {"huma.b"}, "huma.b": {"huma.a"}, "huma.c": set()}) == [["huma.a", "huma.b"]]
    assert layer("huma.sim.world") < layer("huma.bench.runner")
