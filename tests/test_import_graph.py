"""The package's imports run one way, when it is imported and when it runs: neither the
import-time graph nor the run-time one (imports inside functions and type-only imports too) has
a cycle (checked against networkx on the real package, and shown able to find one on a package
written here), the contract is the ground floor, and docs/architecture.md shows the diagram the
script draws."""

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


@pytest.fixture(scope="module")
def run_edges():
    return import_graph.graph(run_time=True)


def _circles(edges: dict[str, set[str]]) -> list[set[str]]:
    g = nx.DiGraph([(a, b) for a, targets in edges.items() for b in targets])
    return [c for c in nx.strongly_connected_components(g) if len(c) > 1]


def test_the_package_has_no_import_cycle(edges):
    assert import_graph.cycles(edges) == []
    assert _circles(edges) == []


def test_the_package_has_no_cycle_when_it_runs(run_edges):
    """Imports on demand and type-only imports count: still no circle of modules."""
    assert _circles(run_edges) == [], _circles(run_edges)
    assert import_graph.cycles(run_edges) == []


def _reach(edges: dict[str, set[str]], module: str) -> set[str]:
    g = nx.DiGraph([(a, b) for a, targets in edges.items() for b in targets])
    g.add_node(module)
    return nx.descendants(g, module)


def test_the_contract_is_the_ground_floor(run_edges):
    """What hooks and plugins receive imports only leaves; the hooks' specs only the contract;
    the kernel never reaches the report, nor the map the configuration, even on demand."""
    leaves = {"missionsim.errors", "missionsim.params"}
    assert run_edges["missionsim.contracts"] <= leaves
    assert _reach(run_edges, "missionsim.hookspecs") <= leaves | {"missionsim.contracts"}
    assert run_edges["missionsim.presenters"] == set()
    for module in ("missionsim.kernel.mission", "missionsim.kernel.conformal"):
        assert not {m for m in _reach(run_edges, module) if m.startswith("missionsim.report")}
    assert "missionsim.kernel.mission" not in _reach(run_edges, "missionsim.kernel.conformal")
    assert "missionsim.world.grid" not in _reach(run_edges, "missionsim.world.raster")


def test_the_walk_sees_the_imports_that_run(edges):
    assert "missionsim.hookspecs" in edges["missionsim.plugins"]
    assert "missionsim.config.schema" in edges["missionsim.config"]
    assert "missionsim.errors" in edges["missionsim.config.scenario"]
    assert len(edges) >= 60  # every module of the package


def test_the_run_time_walk_sees_imports_on_demand_and_for_types(edges, run_edges):
    # missionsim/__init__.py registers the report's drawing functions, imported when called
    assert "missionsim.report.notebook" in run_edges["missionsim"]
    assert "missionsim.report.notebook" not in edges["missionsim"]
    # campaign.expansion builds a mission's map on demand; hookspecs names the contract's types
    assert "missionsim.world.grid" in run_edges["missionsim.campaign.expansion"] - \
        edges["missionsim.campaign.expansion"]
    assert run_edges["missionsim.hookspecs"] == {"missionsim.contracts"}
    for module, targets in edges.items():  # the run-time graph holds the import-time one
        assert targets <= run_edges[module], module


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
    run = import_graph.graph(package, run_time=True)  # the function's and the type's import count
    assert run["pkg.b"] == {"pkg.c", "pkg.sub.d"}
    assert import_graph.cycles(run) == [["pkg.a", "pkg.b", "pkg.c", "pkg.sub.d"]]
    assert sorted(map(sorted, _circles(run))) == [["pkg.a", "pkg.b", "pkg.c", "pkg.sub.d"]]


def test_the_architecture_page_shows_the_current_diagram():
    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert import_graph.replace_diagram(page, import_graph.mermaid()) == page, \
        "docs/architecture.md is stale: run python docs/import_graph.py --write"
