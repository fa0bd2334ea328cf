"""The package's imports run one way: the import-time graph has no cycle (checked against
networkx on the real package, and shown able to find one on a package written here), the
configuration layers import in the documented direction, and docs/architecture.md shows the
diagram the script draws."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_script():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "docs" / "import_graph.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["import_graph"] = module
    spec.loader.exec_module(module)
    return module


import_graph = _load_script()


@pytest.fixture(scope="module")
def edges():
    return import_graph.graph()


def test_the_package_has_no_import_cycle(edges):
    assert import_graph.cycles(edges) == []
    g = nx.DiGraph([(a, b) for a, targets in edges.items() for b in targets])
    assert nx.is_directed_acyclic_graph(g), list(nx.simple_cycles(g))[:3]


def test_the_walk_sees_the_imports_that_run(edges):
    assert "missionsim.hookspecs" in edges["missionsim.plugins"]
    assert "missionsim.config.schema" in edges["missionsim.config"]
    assert "missionsim.errors" in edges["missionsim.config.scenario"]
    assert len(edges) >= 60  # every module of the package


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_a_cycle_is_found_and_lazy_or_typing_imports_are_not_counted(tmp_path):
    package = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "from pkg import b\n",
        "b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import c\n"
                "def f():\n    from pkg import c\n"
                "try:\n    from pkg.sub import d\nexcept ImportError:\n    pass\n",
        "c.py": "import pkg.a\n",
        "sub/__init__.py": "from . import d\n",
        "sub/d.py": "from ..a import thing\n",
    })
    edges = import_graph.graph(package)
    assert edges["pkg.b"] == {"pkg.sub.d"}
    assert edges["pkg.sub"] == {"pkg.sub.d"}
    assert edges["pkg.sub.d"] == {"pkg.a"}
    assert edges["pkg.a"] == {"pkg.b"}
    assert import_graph.cycles(edges) == [["pkg.a", "pkg.b", "pkg.sub.d"]]


def test_the_architecture_page_shows_the_current_diagram():
    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert import_graph.replace_diagram(page, import_graph.mermaid()) == page, \
        "docs/architecture.md is stale: run python docs/import_graph.py --write"
