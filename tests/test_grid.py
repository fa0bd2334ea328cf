"""The terrain grid (docs/reference.md §2.1): seeded random maps, the connectivity guarantee, CSV map files.

Connectivity is checked with networkx on an independently built 8-connected corner graph: an
axis edge is passable iff at least one in-map cell beside it is free, a diagonal iff the cell it
crosses is free.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

import missionsim
from missionsim.errors import ConfigError
from missionsim.world.grid import (
    Grid,
    grid_for,
    node_is_locked,
    random_grid,
    read_csv_grid,
    write_csv_grid,
)

VALUES = (0.1, 0.35, 0.55, 0.75, 1.0)
DENSE = (0.1375, 0.1375, 0.1375, 0.1375, 0.45)   # p(obstacle) = 0.45


def corner_graph(terrain: np.ndarray, obstacle: float) -> nx.Graph:
    h, w = terrain.shape
    free = terrain < obstacle

    def cell_free(i, j):
        return 0 <= i < w and 0 <= j < h and bool(free[j, i])

    g = nx.Graph()
    g.add_nodes_from((x, y) for x in range(w + 1) for y in range(h + 1))
    for x in range(w + 1):
        for y in range(h + 1):
            if x < w and (cell_free(x, y - 1) or cell_free(x, y)):
                g.add_edge((x, y), (x + 1, y))
            if y < h and (cell_free(x - 1, y) or cell_free(x, y)):
                g.add_edge((x, y), (x, y + 1))
            if x < w and y < h and cell_free(x, y):
                g.add_edge((x, y), (x + 1, y + 1))
                g.add_edge((x + 1, y), (x, y + 1))
    return g


def test_random_grid_is_deterministic_per_seed():
    for seed in (0, 7, 123):
        a = random_grid(12, 10, seed, VALUES, None, 1.0, (1, 1), (10, 8))
        b = random_grid(12, 10, seed, VALUES, None, 1.0, (1, 1), (10, 8))
        assert isinstance(a, Grid)
        np.testing.assert_array_equal(a.terrain, b.terrain)
        assert a.draws == b.draws
        assert a.terrain.shape == (10, 12)
        assert a.width == 12 and a.height == 10
        assert a.obstacle == 1.0


def test_random_grid_differs_across_seeds():
    maps = [random_grid(12, 10, s, VALUES, None, 1.0, (1, 1), (10, 8)).terrain for s in range(8)]
    for i in range(len(maps)):
        for j in range(i + 1, len(maps)):
            assert not np.array_equal(maps[i], maps[j]), (i, j)


def test_random_grid_draws_only_the_given_values():
    g = random_grid(15, 11, 3, VALUES, None, 1.0, (0, 0), (15, 11))
    assert set(np.unique(g.terrain)).issubset(VALUES)
    g = random_grid(15, 11, 3, VALUES, (0.0, 0.0, 1.0, 0.0, 0.0), 1.0, (0, 0), (15, 11))
    assert (g.terrain == 0.55).all()
    assert g.draws == 1


def test_random_grid_follows_the_probabilities():
    probs = (0.4, 0.3, 0.2, 0.1, 0.0)
    g = random_grid(80, 80, 5, VALUES, probs, 1.0, (0, 0), (80, 80))
    freq = [(g.terrain == v).mean() for v in VALUES]
    np.testing.assert_allclose(freq, probs, atol=0.02)
    g = random_grid(80, 80, 5, VALUES, None, 1.0, (0, 0), (80, 80))   # uniform by default
    freq = [(g.terrain == v).mean() for v in VALUES]
    np.testing.assert_allclose(freq, [0.2] * 5, atol=0.02)


@pytest.mark.parametrize("probs", [None, DENSE])
def test_random_grid_always_connects_start_and_goal(probs):
    for seed in range(25):
        start, goal = (1, 1), (10, 8)
        g = random_grid(12, 10, seed, VALUES, probs, 1.0, start, goal)
        assert nx.has_path(corner_graph(g.terrain, 1.0), start, goal), seed


def test_random_grid_connects_under_a_lower_obstacle_threshold():
    for seed in range(10):
        g = random_grid(10, 8, seed, VALUES, None, 0.75, (0, 0), (10, 8))
        assert g.obstacle == 0.75
        assert nx.has_path(corner_graph(g.terrain, 0.75), (0, 0), (10, 8)), seed


def test_random_grid_redraws_a_dense_map_and_reports_it():
    draws = {}
    for seed in range(25):
        g = random_grid(12, 10, seed, VALUES, DENSE, 1.0, (1, 1), (10, 8))
        draws[seed] = g.draws
        assert g.draws >= 1
        if g.draws > 1:  # the redraw is still deterministic
            again = random_grid(12, 10, seed, VALUES, DENSE, 1.0, (1, 1), (10, 8))
            assert again.draws == g.draws
            np.testing.assert_array_equal(again.terrain, g.terrain)
    assert max(draws.values()) > 1, draws


def test_random_grid_gives_up_on_a_hopeless_map():
    # every cell an obstacle: start and goal can never be joined
    with pytest.raises(ConfigError) as err:
        random_grid(3, 3, 1, VALUES, (0.0, 0.0, 0.0, 0.0, 1.0), 1.0, (0, 0), (3, 3))
    assert "map." in str(err.value)


# --------------------------------------------------------------------------- CSV
def test_csv_round_trip(tmp_path):
    g = random_grid(9, 6, 4, VALUES, None, 1.0, (0, 0), (9, 6))
    path = tmp_path / "m.csv"
    write_csv_grid(g, path)
    back = read_csv_grid(path, 1.0)
    np.testing.assert_array_equal(back.terrain, g.terrain)
    assert back.obstacle == 1.0
    assert back.draws == 1
    assert len(path.read_text().strip().splitlines()) == 6          # H lines
    assert all(len(line.split(",")) == 9 for line in path.read_text().strip().splitlines())


def test_csv_round_trip_keeps_full_precision(tmp_path):
    terrain = np.array([[0.123456789, 0.3], [0.7071067811865476, 0.25]])
    path = tmp_path / "m.csv"
    write_csv_grid(Grid(terrain=terrain, obstacle=1.0), path)
    np.testing.assert_array_equal(read_csv_grid(path, 1.0).terrain, terrain)


def test_csv_first_line_is_row_zero(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("0.1,0.35,0.55\n0.75,1.0,0.1\n")
    g = read_csv_grid(path, 1.0)
    assert g.width == 3 and g.height == 2
    np.testing.assert_array_equal(g.terrain[0], [0.1, 0.35, 0.55])   # y in [0, 1]
    np.testing.assert_array_equal(g.terrain[1], [0.75, 1.0, 0.1])
    assert g.terrain[1, 1] == 1.0                                     # cell (i=1, j=1)
    assert g.blocked.tolist() == [[False, False, False], [False, True, False]]
    # written back, the first line is still row j = 0
    out = tmp_path / "w.csv"
    write_csv_grid(g, out)
    assert [float(v) for v in out.read_text().splitlines()[0].split(",")] == [0.1, 0.35, 0.55]


def test_csv_map_through_a_scenario(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("0.1,0.35,0.55,0.1\n0.75,1.0,0.1,0.35\n0.1,0.1,0.1,0.1\n")
    sc = missionsim.load_scenario({"name": "t", "map": {"file": str(path)},
                                   "vehicle": {"start": [0, 0], "goal": [4, 3]}})
    g = grid_for(sc)
    assert g.terrain.shape == (3, 4)
    np.testing.assert_array_equal(g.terrain[0], [0.1, 0.35, 0.55, 0.1])


@pytest.mark.parametrize("text,what", [
    ("0.1,0.35,0.55\n0.75,1.0\n", "ragged"),
    ("0.1,0.35\n0.75,1.0,0.1\n", "ragged"),
    ("0.1,abc,0.55\n0.75,1.0,0.1\n", "non-numeric"),
    ("0.1;0.35;0.55\n", "non-numeric"),
    ("", "empty"),
])
def test_bad_csv_raises_config_error_naming_map_file(tmp_path, text, what):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_csv_grid(path, 1.0)
    assert err.value.key == "map.file"
    assert "map.file" in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_csv_through_a_scenario_names_map_file(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("0.1,0.35,0.55\n0.75,x,0.1\n")
    sc = missionsim.load_scenario({"name": "t", "map": {"file": str(path)},
                                   "vehicle": {"start": [0, 0], "goal": [3, 2]}})
    with pytest.raises(ConfigError) as err:
        grid_for(sc)
    assert "map.file" in str(err.value)


def test_missing_csv_raises_config_error(tmp_path):
    with pytest.raises(ConfigError) as err:
        read_csv_grid(tmp_path / "nope.csv", 1.0)
    assert err.value.key == "map.file"


# --------------------------------------------------------------------------- locked nodes
def test_node_is_locked():
    t = np.full((4, 5), 0.35)
    # node (2, 2) has the cells (1, 1), (2, 1), (1, 2), (2, 2) around it
    for i, j in ((1, 1), (2, 1), (1, 2), (2, 2)):
        t[j, i] = 1.0
    g = Grid(terrain=t, obstacle=1.0)
    assert node_is_locked(g, (2, 2))
    assert not node_is_locked(g, (1, 1))    # (0, 0) etc. free
    assert not node_is_locked(g, (3, 3))
    t2 = t.copy()
    t2[2, 2] = 0.75                          # one free cell around it
    assert not node_is_locked(Grid(terrain=t2, obstacle=1.0), (2, 2))
    assert node_is_locked(Grid(terrain=t2, obstacle=0.75), (2, 2))   # threshold counts


def test_node_is_locked_on_the_border():
    t = np.full((3, 3), 0.1)
    t[0, 0] = 1.0
    g = Grid(terrain=t, obstacle=1.0)
    assert node_is_locked(g, (0, 0))         # corner node: one cell, an obstacle
    assert not node_is_locked(g, (1, 0))     # cell (1, 0) free
    t[1, 0] = 1.0
    g = Grid(terrain=t, obstacle=1.0)
    assert node_is_locked(g, (0, 1))         # border node: cells (0, 0), (0, 1)
    assert not node_is_locked(g, (3, 3))
    assert not node_is_locked(Grid(terrain=np.full((2, 2), 0.1)), (2, 2))
    # a locked node has no edge at all in the corner graph, an unlocked one has one
    g = Grid(terrain=t, obstacle=1.0)
    cg = corner_graph(t, 1.0)
    for x in range(4):
        for y in range(4):
            assert node_is_locked(g, (x, y)) == (cg.degree((x, y)) == 0), (x, y)


def test_small_maps_are_joined_by_search_as_networkx_and_scipy_label_them(monkeypatch):
    """Maps up to SMALL_MAP_CELLS cells are checked by a search in Python (no scipy.ndimage
    import); its answer is networkx's on the corner graph and scipy.ndimage.label's."""
    from missionsim.world import grid

    rng = np.random.default_rng(11)
    answers = []
    for _ in range(60):
        w, h = int(rng.integers(1, 14)), int(rng.integers(1, 12))
        terrain = np.where(rng.random((h, w)) < rng.uniform(0.2, 0.6), 1.0, 0.5)
        start = (int(rng.integers(0, w + 1)), int(rng.integers(0, h + 1)))
        goal = (int(rng.integers(0, w + 1)), int(rng.integers(0, h + 1)))
        searched = grid.nodes_connected(terrain, 1.0, start, goal)
        monkeypatch.setattr(grid, "SMALL_MAP_CELLS", 0)
        labelled = grid.nodes_connected(terrain, 1.0, start, goal)
        monkeypatch.undo()
        touches_free = any(
            0 <= i < w and 0 <= j < h and terrain[j, i] < 1.0
            for x, y in (start,) for i, j in ((x - 1, y - 1), (x, y - 1), (x - 1, y), (x, y)))
        oracle = touches_free and nx.has_path(corner_graph(terrain, 1.0), start, goal)
        assert searched == labelled == oracle, (terrain, start, goal)
        answers.append(searched)
    assert 10 < sum(answers) < 50  # both answers occur
