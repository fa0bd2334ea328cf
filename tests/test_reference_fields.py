"""Cost-to-go fields (docs/reference.md §2.4 step 3, §2.6) against networkx Dijkstra on an independent graph.

The oracle graph is built here from scratch: 8-connected corner nodes; an axis edge runs between
the (one or two) in-map cells beside it and takes the smaller terrain, a diagonal takes its cell's
terrain; an edge whose terrain is an obstacle is absent.  Edge weights follow docs/reference.md §2.6:
w_time (l/v)/T0 + w_terrain te l/D0 + w_prognosis p1 L(te, v)^p3 (l/v)/K0,
L(te, v) = 50 (v te^0.2 + te v^0.5).
"""

from __future__ import annotations

import math
import types

import networkx as nx
import numpy as np
import pytest

from missionsim.config import FaultConfig
from missionsim.health.paris import ParisLaw
from missionsim.planning.costs import Scales, WeightedCost
from missionsim.planning.fields.reference import CornerGraph, Field

VALUES = (0.1, 0.35, 0.55, 0.75, 1.0)
SPEEDS = (0.2, 0.25, 0.4)
P1, P3 = 5e-5, 3.0   # docs/reference.md, Scenario file defaults, as in FaultConfig()


def oracle_edges(terrain: np.ndarray, obstacle: float):
    """[(node_a, node_b, length, terrain)] of the passable corner-graph edges."""
    h, w = terrain.shape

    def te(cells):
        vals = [terrain[j, i] for i, j in cells if 0 <= i < w and 0 <= j < h]
        return min(vals)

    out = []
    for x in range(w + 1):
        for y in range(h + 1):
            if x < w:
                out.append(((x, y), (x + 1, y), 1.0, te([(x, y - 1), (x, y)])))
            if y < h:
                out.append(((x, y), (x, y + 1), 1.0, te([(x - 1, y), (x, y)])))
            if x < w and y < h:
                out.append(((x, y), (x + 1, y + 1), math.sqrt(2.0), terrain[y, x]))
                out.append(((x + 1, y), (x, y + 1), math.sqrt(2.0), terrain[y, x]))
    return [e for e in out if e[3] < obstacle]


def oracle_weight(length, te, v, weights, scales):
    wt, wd, wp = weights
    load = 50.0 * (v * te ** 0.2 + te * v ** 0.5)
    return (wt * (length / v) / scales[0] + wd * te * length / scales[1]
            + wp * P1 * load ** P3 * (length / v) / scales[2])


def oracle_graph(terrain, obstacle, v, weights, scales) -> nx.Graph:
    h, w = terrain.shape
    g = nx.Graph()
    g.add_nodes_from((x, y) for x in range(w + 1) for y in range(h + 1))
    for a, b, length, te in oracle_edges(terrain, obstacle):
        g.add_edge(a, b, weight=oracle_weight(length, te, v, weights, scales))
    return g


def node_xy(n: int, width: int) -> tuple[int, int]:
    return (n % (width + 1), n // (width + 1))


def node_id(xy, width: int) -> int:
    return xy[1] * (width + 1) + xy[0]


def make_fields(terrain, obstacle, goal, weights, scales, speeds=SPEEDS):
    h, w = terrain.shape
    cost_fn = WeightedCost(types.SimpleNamespace(w_time=weights[0], w_terrain=weights[1],
                                                 w_prognosis=weights[2]))
    fault_model = ParisLaw(FaultConfig())
    graph = CornerGraph(w, h)
    fields = graph.fields(terrain, obstacle, node_id(goal, w), speeds, cost_fn, fault_model,
                          Scales(time=scales[0], terrain=scales[1], damage=scales[2]))
    return graph, fields


WEIGHTS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.2, 0.3, 0.5), (0.5, 0.5, 0.0)]
SCALES = [(1.0, 1.0, 1.0), (47.0, 2.3, 0.031)]


def check_against_oracle(terrain, obstacle, goal, weights, scales):
    h, w = terrain.shape
    graph, fields = make_fields(terrain, obstacle, goal, weights, scales)
    assert len(fields) == len(SPEEDS)
    n_nodes = (w + 1) * (h + 1)
    for v, field in zip(SPEEDS, fields):
        assert isinstance(field, Field)
        assert field.cost.shape == (n_nodes,) and field.next_hop.shape == (n_nodes,)
        g = oracle_graph(terrain, obstacle, v, weights, scales)
        dist = nx.single_source_dijkstra_path_length(g, goal, weight="weight")
        want = np.full(n_nodes, np.inf)
        for xy, d in dist.items():
            want[node_id(xy, w)] = d
        np.testing.assert_array_equal(np.isfinite(field.cost), np.isfinite(want))
        fin = np.isfinite(want)
        np.testing.assert_allclose(field.cost[fin], want[fin], rtol=1e-9, atol=0.0)
        assert field.cost[node_id(goal, w)] == 0.0
        assert field.next_hop[node_id(goal, w)] == -1
        assert (field.next_hop[~fin] == -1).all()
        # following next_hop from every reachable node reaches the goal at the field's cost
        for n in np.flatnonzero(fin):
            total, cur, hops = 0.0, int(n), 0
            while cur != node_id(goal, w):
                nxt = int(field.next_hop[cur])
                a, b = node_xy(cur, w), node_xy(nxt, w)
                assert g.has_edge(a, b), (a, b)
                total += g[a][b]["weight"]
                cur = nxt
                hops += 1
                assert hops <= n_nodes
            assert total == pytest.approx(field.cost[n], rel=1e-9, abs=1e-300)
    return graph, fields


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("seed", range(3))
def test_fields_match_networkx_dijkstra(weights, seed):
    rng = np.random.default_rng(seed)
    w, h = 9, 7
    terrain = rng.choice(VALUES, size=(h, w), p=[0.175, 0.175, 0.175, 0.175, 0.3])
    goal = (int(rng.integers(0, w + 1)), int(rng.integers(0, h + 1)))
    scales = SCALES[seed % 2]
    check_against_oracle(terrain, 1.0, goal, weights, scales)


@pytest.mark.parametrize("weights", [(0.0, 1.0, 0.0), (0.2, 0.3, 0.5)])
def test_fields_with_a_lower_obstacle_threshold_and_belief_values(weights):
    rng = np.random.default_rng(42)
    w, h = 8, 6
    terrain = rng.choice(VALUES, size=(h, w))
    terrain[rng.random((h, w)) < 0.25] = 0.55   # an estimator's guess in unobserved cells
    check_against_oracle(terrain, 0.75, (3, 3), weights, (10.0, 1.5, 0.2))


def test_walled_off_region_is_unreachable():
    terrain = np.full((5, 6), 0.35)
    terrain[:, 3] = 1.0                 # a wall of obstacle cells x in [3, 4]
    terrain[2, 1] = 0.1
    graph, fields = check_against_oracle(terrain, 1.0, (1, 1), (0.0, 1.0, 0.0), (1.0, 1.0, 1.0))
    w = 6
    for f in fields:
        for x in range(7):
            for y in range(6):
                # nodes strictly right of the wall (x >= 4) are cut off: the wall edge x = 4
                # still has a free cell on its right, but no edge crosses the wall
                assert np.isfinite(f.cost[node_id((x, y), w)]) == (x <= 3), (x, y)


def test_hand_computed_field():
    # 2 x 1 map, terrain [0.1, 0.55], goal at node (0, 0), terrain weight only
    terrain = np.array([[0.1, 0.55]])
    _, fields = make_fields(terrain, 1.0, (0, 0), (0.0, 1.0, 0.0), (1.0, 1.0, 1.0))
    f = fields[0]
    w = 2
    assert f.cost[node_id((1, 0), w)] == pytest.approx(0.1)             # bottom edge of cell 0
    assert f.cost[node_id((0, 1), w)] == pytest.approx(0.1)             # left border
    assert f.cost[node_id((1, 1), w)] == pytest.approx(0.1 * math.sqrt(2))
    # node (2, 0): (2,0)->(1,0) along the bottom of cell 1: 0.55 + 0.1 = 0.65, against
    # (2,0)->(1,1) diagonally through cell 1: 0.55 sqrt2 + 0.1 sqrt2 = 0.919
    assert f.cost[node_id((2, 0), w)] == pytest.approx(0.65)
    # node (2, 1): (2,1)->(1,1) 0.55 + 0.1 sqrt2 = 0.691 vs (2,1)->(1,0) 0.55 sqrt2 + 0.1 = 0.878
    assert f.cost[node_id((2, 1), w)] == pytest.approx(0.55 + 0.1 * math.sqrt(2))
    assert f.next_hop[node_id((2, 1), w)] == node_id((1, 1), w)


def test_time_only_field_is_distance_over_speed():
    terrain = np.full((4, 5), 0.35)
    _, fields = make_fields(terrain, 1.0, (0, 0), (1.0, 0.0, 0.0), (2.0, 1.0, 1.0))
    for v, f in zip(SPEEDS, fields):
        # octile distance from (5, 4) to (0, 0): 4 diagonals + 1 straight
        assert f.cost[node_id((5, 4), 5)] == pytest.approx((4 * math.sqrt(2) + 1) / v / 2.0)


def test_paths_follow_next_hop_to_the_goal():
    rng = np.random.default_rng(9)
    w, h = 10, 8
    terrain = rng.choice(VALUES, size=(h, w), p=[0.2, 0.2, 0.2, 0.2, 0.2])
    goal = (8, 6)
    weights, scales = (0.2, 0.3, 0.5), (1.0, 1.0, 1.0)
    graph, fields = make_fields(terrain, 1.0, goal, weights, scales)
    gid = node_id(goal, w)
    for v, field in zip(SPEEDS, fields):
        g = oracle_graph(terrain, 1.0, v, weights, scales)
        reachable = np.flatnonzero(np.isfinite(field.cost))
        starts = rng.choice(reachable, size=min(12, reachable.size), replace=False)
        starts = np.append(starts, gid)
        paths = graph.paths(field, starts)
        assert paths.shape[0] == starts.size
        counts = (paths >= 0).sum(axis=1)
        assert paths.shape[1] == counts.max()
        for row, s, c in zip(paths, starts, counts):
            assert row[0] == s
            assert (row[:c] >= 0).all() and (row[c:] == -1).all()
            assert row[c - 1] == gid
            total = 0.0
            for a, b in zip(row[: c - 1], row[1:c]):
                total += g[node_xy(int(a), w)][node_xy(int(b), w)]["weight"]
            assert total == pytest.approx(field.cost[s], rel=1e-9, abs=1e-300)
            want = nx.dijkstra_path_length(g, node_xy(int(s), w), goal)
            assert total == pytest.approx(want, rel=1e-9, abs=1e-300)


def test_edges_between_finds_each_neighbour_edge():
    w, h = 4, 3
    graph = CornerGraph(w, h)
    for n in range(graph.n_nodes):
        x, y = node_xy(n, w)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                if (dx, dy) == (0, 0) or not (0 <= x + dx <= w and 0 <= y + dy <= h):
                    continue
                m = node_id((x + dx, y + dy), w)
                e = int(graph.edges_between(np.array([n]), np.array([m]))[0])
                assert e >= 0
                assert {int(graph.u[e]), int(graph.v[e])} == {n, m}
                assert graph.length[e] == pytest.approx(math.hypot(dx, dy))
