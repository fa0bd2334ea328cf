"""End-to-end optimality of the receding-horizon planner on fully observed maps (docs/reference.md §2.4).

With a sensor range larger than the map every cell is observed at the first sweep, so the belief
is the truth.  From any position the plan "drive the straight segment to the next node of a
least-cost corner-graph path, then follow that path" is always a candidate, and what remains of
the chosen plan after driving to s'' is again a candidate at s''.  Hence the executed terrain cost
(w_terrain = 1) can never exceed the least terrain cost over the 8-connected corner graph, and
the executed path length (w_time = 1) never the graph's shortest path length.  The oracle graph
is built here with networkx: axis edges take the smaller adjacent terrain, diagonals their cell's,
obstacle edges are absent.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

import missionsim
from missionsim.world.grid import grid_for

SLACK = 1e-9
DENSE = [0.15, 0.15, 0.15, 0.15, 0.4]   # p(obstacle) = 0.4

MAPS = [  # (width, height, start, goal, map seed, probabilities)
    *[(12, 10, (1, 1), (10, 8), s, None) for s in range(7)],
    *[(20, 16, (3, 2), (18, 15), s, None) for s in range(7, 12)],
    (12, 10, (11, 0), (0, 10), 3, None),
    *[(14, 12, (1, 1), (13, 11), s, DENSE) for s in range(3)],
]


def scenario(width, height, start, goal, seed, probabilities, weights, speeds=None):
    vehicle = {"start": list(start), "goal": list(goal), "sensor_range": 40}
    if speeds is not None:
        vehicle["speeds"] = list(speeds)
    return missionsim.load_scenario({
        "name": "t",
        "map": {"width": width, "height": height, "seed": seed,
                **({"probabilities": probabilities} if probabilities else {})},
        "vehicle": vehicle,
        "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
        "fault": {"critical": 1e9},
    })


def corner_graph(terrain: np.ndarray, obstacle: float) -> nx.Graph:
    """Edges carry 'terrain' (te * l) and 'length' (l)."""
    h, w = terrain.shape

    def te(cells):
        return min(terrain[j, i] for i, j in cells if 0 <= i < w and 0 <= j < h)

    g = nx.Graph()
    for x in range(w + 1):
        for y in range(h + 1):
            edges = []
            if x < w:
                edges.append(((x + 1, y), 1.0, te([(x, y - 1), (x, y)])))
            if y < h:
                edges.append(((x, y + 1), 1.0, te([(x - 1, y), (x, y)])))
            if x < w and y < h:
                edges.append(((x + 1, y + 1), math.sqrt(2), terrain[y, x]))
            for b, length, t in edges:
                if t < obstacle:
                    g.add_edge((x, y), b, terrain=t * length, length=length)
            if x < w and y < h and terrain[y, x] < obstacle:
                g.add_edge((x + 1, y), (x, y + 1), terrain=terrain[y, x] * math.sqrt(2),
                           length=math.sqrt(2))
    return g


def executed_polyline(result) -> np.ndarray:
    plans = result.plans
    pts = [(plans.x.iloc[0], plans.y.iloc[0])]
    for row in plans.itertuples():
        assert (row.x, row.y) == pts[-1]           # each replan starts where the last ended
        pts.append((row.exec_x, row.exec_y))
    return np.array(pts, dtype=float)


def dense_terrain_cost_and_entry(pts: np.ndarray, terrain: np.ndarray, obstacle: float, n=20000):
    """Dense-sampling terrain cost of a polyline (shared-edge rule) and whether any sample lies
    in an obstacle's interior or on an edge with obstacles (or the border) on both sides."""
    h, w = terrain.shape
    total, entered = 0.0, False
    for a, b in zip(pts[:-1], pts[1:]):
        length = math.hypot(*(b - a))
        if length == 0:
            continue
        t = (np.arange(n) + 0.5) / n
        x = a[0] + t * (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        if a[0] == b[0] and float(a[0]).is_integer():
            X = int(a[0])
            j = np.minimum(np.floor(y).astype(int), h - 1)
            te = np.stack([terrain[j, c] for c in (X - 1, X) if 0 <= c < w]).min(axis=0)
        elif a[1] == b[1] and float(a[1]).is_integer():
            Y = int(a[1])
            i = np.minimum(np.floor(x).astype(int), w - 1)
            te = np.stack([terrain[r, i] for r in (Y - 1, Y) if 0 <= r < h]).min(axis=0)
        else:
            te = terrain[np.minimum(np.floor(y).astype(int), h - 1),
                         np.minimum(np.floor(x).astype(int), w - 1)]
        total += float(te.sum()) * length / n
        entered |= bool((te >= obstacle).any())
    return total, entered


@pytest.mark.parametrize("width,height,start,goal,seed,probs", MAPS)
def test_terrain_optimal_never_worse_than_corner_graph(width, height, start, goal, seed, probs):
    sc = scenario(width, height, start, goal, seed, probs, (0.0, 1.0, 0.0))
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert result.observed.all()
    grid = grid_for(sc)
    g = corner_graph(grid.terrain, grid.obstacle)
    best = nx.dijkstra_path_length(g, start, goal, weight="terrain")
    executed = float(result.summary["terrain_cost"])
    assert executed <= best + SLACK, (executed, best)
    # the first plan already promises no more than the graph optimum, and the vehicle
    # never does worse than it promised
    assert float(result.plans.plan_terrain.iloc[0]) <= best + SLACK
    assert executed <= float(result.plans.plan_terrain.iloc[0]) + SLACK
    # the executed polyline, measured independently: ends at the goal, enters no obstacle, and
    # its terrain cost and length agree with the summary
    pts = executed_polyline(result)
    assert tuple(pts[0]) == start and tuple(pts[-1]) == goal
    dense, entered = dense_terrain_cost_and_entry(pts, grid.terrain, grid.obstacle)
    assert not entered
    assert executed == pytest.approx(dense, rel=1e-3)
    assert float(result.summary["path_length"]) == pytest.approx(
        float(np.hypot(*np.diff(pts, axis=0).T).sum()), rel=1e-9)


@pytest.mark.parametrize("width,height,start,goal,seed,probs", MAPS[::2])
def test_time_optimal_never_longer_than_corner_graph(width, height, start, goal, seed, probs):
    speeds = (0.2, 0.25, 0.4)
    sc = scenario(width, height, start, goal, seed, probs, (1.0, 0.0, 0.0), speeds)
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    grid = grid_for(sc)
    g = corner_graph(grid.terrain, grid.obstacle)
    shortest = nx.dijkstra_path_length(g, start, goal, weight="length")
    assert float(result.summary["path_length"]) <= shortest + SLACK
    assert float(result.summary["path_length"]) >= math.dist(start, goal) - SLACK
    assert len(result.plans) > 0
    assert (result.plans.speed == max(speeds)).all()
    pts = executed_polyline(result)
    _, entered = dense_terrain_cost_and_entry(pts, grid.terrain, grid.obstacle)
    assert not entered


def test_time_optimal_uses_the_fastest_speed_whatever_its_position_in_the_list():
    speeds = (0.4, 0.2, 0.25)
    sc = scenario(12, 10, (1, 1), (10, 8), 2, None, (1.0, 0.0, 0.0), speeds)
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert (result.plans.speed == 0.4).all()


@pytest.mark.parametrize("speeds", [(0.2, 0.25, 0.4), (0.4, 0.2, 0.25)])
def test_terrain_optimal_takes_the_first_speed(speeds):
    # terrain cost does not depend on speed: every speed ties and the first one wins (docs/reference.md §2.4, step 6)
    sc = scenario(12, 10, (1, 1), (10, 8), 4, None, (0.0, 1.0, 0.0), speeds)
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert (result.plans.speed == speeds[0]).all()


@pytest.mark.parametrize("seed,weights", [(0, (1.0, 0.0, 0.0)), (1, (0.0, 1.0, 0.0)),
                                          (2, (0.2, 0.3, 0.5)), (3, (0.0, 0.0, 1.0))])
def test_partially_observed_mission_never_enters_a_true_obstacle(seed, weights):
    sc = missionsim.load_scenario({
        "name": "t", "map": {"width": 14, "height": 12, "seed": seed, "probabilities": DENSE},
        "vehicle": {"start": [1, 1], "goal": [13, 11], "sensor_range": 3},
        "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
        "fault": {"critical": 1e9}})
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    grid = grid_for(sc)
    pts = executed_polyline(result)
    dense, entered = dense_terrain_cost_and_entry(pts, grid.terrain, grid.obstacle)
    assert not entered
    assert float(result.summary["terrain_cost"]) == pytest.approx(dense, rel=1e-3)


def damage_optimum_networkx(grid, start, goal, sc) -> float:
    """The least damage drive of any corner-graph path: each edge of length l on terrain te
    costs l * min over the speeds of p1 L(te, v)^p3 / v (the Paris drive, written out here)."""
    f = sc.fault
    speeds = sc.vehicle.speeds

    def per_length(te):
        return min(f.p1 * (50.0 * (v * te ** 0.2 + te * v ** 0.5)) ** f.p3 / v for v in speeds)

    g = corner_graph(grid.terrain, grid.obstacle)
    for _a, _b, data in g.edges(data=True):
        te = data["terrain"] / data["length"]
        data["damage"] = data["length"] * per_length(te)
    return nx.dijkstra_path_length(g, start, goal, weight="damage")


@pytest.fixture(scope="module")
def full_knowledge_damage():
    """Prognosis-only and terrain-only missions on fully observed maps, with their damage
    optimum."""
    rows = []
    for width, height, start, goal, seed, probs in MAPS:
        s3 = scenario(width, height, start, goal, seed, probs, (0.0, 0.0, 1.0))
        s2 = scenario(width, height, start, goal, seed, probs, (0.0, 1.0, 0.0))
        a, b = missionsim.run_mission(s3), missionsim.run_mission(s2)
        assert a.summary["outcome"] == b.summary["outcome"] == "goal_reached"
        best = damage_optimum_networkx(grid_for(s3), start, goal, s3)
        rows.append((a.summary["damage"], b.summary["damage"], best))
    return np.array(rows)


def test_prognosis_optimal_damage_is_within_one_percent_of_the_optimum(full_knowledge_damage):
    """With the whole map known and w_prognosis = 1 the executed damage is at most 1% above the
    least damage of any corner-graph path (the executed path is any-angle, so it may be below:
    by up to 2.4% on these maps)."""
    s3, _, best = full_knowledge_damage.T
    assert np.all(s3 <= 1.01 * best), s3 / best
    assert np.all(s3 >= 0.95 * best), s3 / best


def test_prognosis_optimal_damage_against_terrain_optimal(full_knowledge_damage):
    """The prognosis planner minimises the FVaR of the end fault, not the damage: near f = 0 the
    order of the loads matters (noise drives the crack until growth takes over), so a plan with
    a little more damage can have the lower 95% quantile.  A Monte Carlo of the truth confirms
    it on the one map of these where it happens (docs/results.md).  So: never more than 0.5%
    above terrain-only planning's damage, and no more on most maps."""
    s3, s2, _ = full_knowledge_damage.T
    assert np.all(s3 <= 1.005 * s2), s3 / s2
    assert np.mean(s3 <= s2 + 1e-12) >= 0.9
    assert np.mean(s3 < s2 - 1e-9) >= 0.5  # and strictly less on many
