"""The import graph of the missionsim package, read from its source with ``ast``.

    python docs/import_graph.py            # the Mermaid diagram of docs/architecture.md
    python docs/import_graph.py --write    # rewrite that diagram in docs/architecture.md
    python docs/import_graph.py --cycles   # the circles of modules (networkx), import and run time

Two graphs are read.  The *import-time* graph counts the imports that run when a module is
imported: those at module level, in a ``try`` or an ``if`` there, but not under
``if TYPE_CHECKING:`` and not inside a function.  The *run-time* graph counts every import a
module names, wherever it is: inside a function too (an import on demand, which is how the
command line stays fast) and under ``if TYPE_CHECKING:`` (a type the code is written against).
It is the layering that holds when the code runs, and the one the diagram draws.
tests/test_import_graph.py checks that neither graph has a cycle and that the diagram in
docs/architecture.md is the one this script draws.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "missionsim"
BEGIN = "```mermaid"
END = "```"


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_time_statements(body: list[ast.stmt]):
    """The statements of ``body`` that run at import time, into try/if blocks (not functions,
    classes' methods or ``if TYPE_CHECKING:``)."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                yield from _import_time_statements(node.body)
            yield from _import_time_statements(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody,
                          *(h.body for h in node.handlers)):
                yield from _import_time_statements(block)
        elif isinstance(node, ast.ClassDef):
            yield from _import_time_statements(node.body)


def _all_statements(body: list[ast.stmt]):
    """Every import statement of ``body``, wherever it is (functions, ``if TYPE_CHECKING:``)."""
    for node in ast.walk(ast.Module(body=body, type_ignores=[])):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node


def imports_of(path: Path, modules: set[str], root: Path = ROOT,
               run_time: bool = False) -> set[str]:
    """The modules among ``modules`` that importing ``path`` imports (with ``run_time``: that
    ``path`` names anywhere, in its functions and its type-only imports too)."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    statements = _all_statements if run_time else _import_time_statements
    for node in statements(ast.parse(path.read_text(encoding="utf-8")).body):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            # `from pkg import name`: the submodule pkg.name, else pkg itself
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                       for a in node.names]
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name and not name.startswith(target + "."):
                found.add(target)  # (a module's own parent packages are importing already)
    return found


def graph(package: Path = PACKAGE, run_time: bool = False) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports at import time (with
    ``run_time``: that it imports anywhere, :func:`imports_of`)."""
    root = package.parent
    paths = sorted(package.rglob("*.py"))
    modules = {module_name(p, root) for p in paths}
    return {module_name(p, root): imports_of(p, modules, root, run_time) for p in paths}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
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
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def group(module: str) -> str:
    """The box a module is drawn in: its subpackage, or the module itself at the top level."""
    parts = module.split(".")
    return ".".join(parts[:2])


def package_edges(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = defaultdict(set)
    for source, targets in edges.items():
        for target in targets:
            a, b = group(source), group(target)
            if a != b and b != "missionsim":
                out[a].add(b)
    return out


def mermaid() -> str:
    """The diagram: subpackages and top-level modules, an arrow where one imports the other
    at run time (the run-time graph: on demand and type-only imports too)."""
    edges = package_edges(graph(run_time=True))
    lines = [BEGIN, "flowchart LR"]
    for source in sorted(edges):
        for target in sorted(edges[source]):
            lines.append(f"    {source.replace('missionsim.', '')} --> "
                         f"{target.replace('missionsim.', '')}")
    lines.append(END)
    return "\n".join(lines) + "\n"


def replace_diagram(text: str, diagram: str) -> str:
    start = text.index(BEGIN)
    end = text.index(END + "\n", start + len(BEGIN)) + len(END) + 1
    return text[:start] + diagram + text[end:]


def print_cycles() -> None:
    """The strongly connected components of more than one module (networkx), of both graphs."""
    import networkx as nx

    for label, run_time in (("import time", False), ("run time", True)):
        edges = graph(run_time=run_time)
        g = nx.DiGraph([(a, b) for a, targets in edges.items() for b in targets])
        circles = sorted((sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1),
                         key=len, reverse=True)
        print(f"{label}: {len(edges)} modules, {len(circles)} circle(s) "
              f"{[len(c) for c in circles]}")
        for circle in circles:
            print("  " + " ".join(circle))


if __name__ == "__main__":
    if sys.argv[1:] == ["--cycles"]:
        print_cycles()
    elif sys.argv[1:] == ["--write"]:
        page = ROOT / "docs" / "architecture.md"
        page.write_text(replace_diagram(page.read_text(encoding="utf-8"), mermaid()),
                        encoding="utf-8")
    else:
        print(mermaid(), end="")
