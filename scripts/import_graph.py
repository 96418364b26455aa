#!/usr/bin/env python3
"""Print the import graph of the tfcbf_gen package and exit 1 if it has a cycle.

Reads the sources with ``ast`` (nothing is imported), so it runs without CasADi:

    python3 scripts/import_graph.py [PACKAGE_DIR]     (default: this checkout's tfcbf_gen/)

Every line is ``module -> the package modules it imports`` (at module level or inside a
function; both count, since a function-level import still couples the two modules).
Imports under ``if TYPE_CHECKING:`` are left out: they exist for type annotations only and
are never executed.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tfcbf_gen"


def imports(path: Path, modules: set[str]) -> set[str]:
    """The package modules that ``path`` imports (``from . import x``, ``from .x import y``,
    ``import tfcbf_gen.x``)."""
    found: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level == 0 and not base.startswith("tfcbf_gen"):
                continue
            base = base.removeprefix("tfcbf_gen").lstrip(".")
            if base:
                found.add(base.split(".")[0])
            else:
                found.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("tfcbf_gen."):
                    found.add(a.name.split(".")[1])
    return (found & modules) - {path.stem}


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` except those under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) \
                and node.test.id == "TYPE_CHECKING":
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle as a list of modules (first == last), or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (c := visit(n)):
                return c
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def main() -> int:
    package = Path(sys.argv[1]) if len(sys.argv) > 1 else PACKAGE
    files = {p.stem: p for p in sorted(package.glob("*.py"))}
    graph = {m: imports(p, set(files)) for m, p in files.items()}
    for m in sorted(graph):
        print(f"{m} -> {', '.join(sorted(graph[m])) or '(nothing)'}")
    cycle = find_cycle(graph)
    if cycle:
        print("cycle: " + " -> ".join(cycle))
        return 1
    print("no import cycle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
