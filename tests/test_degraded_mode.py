"""When the remaining life cannot cover the mission (docs/reference.md §2.4 step 5, paper Conclusion): the
"accomplish" rule, the "least_cost" rule, the ``accomplished`` metric and the ``mode`` column.

Oracles: networkx shortest path lengths on the true 8-connected corner graph for the distances
behind ``accomplished``; a hand-made prediction for the rule itself.
"""

from __future__ import annotations

import math
import types

import networkx as nx
import numpy as np
import pytest

import missionsim
from missionsim.planning.progress import accomplished, goal_distances
from missionsim.planning.selection import first_least
from missionsim.world.grid import Grid, grid_for

PAPER = "scenarios/paper/s1_time.toml"


def corner_lengths(grid: Grid) -> nx.Graph:
    """The true corner graph with edge lengths: axis edges beside a free cell, diagonals through
    one (the rule of the cost-to-go fields)."""
    t, ob = grid.terrain, grid.obstacle
    h, w = t.shape
    g = nx.Graph()
    for x in range(w + 1):
        for y in range(h + 1):
            if x < w and min(t[j, x] for j in (y - 1, y) if 0 <= j < h) < ob:
                g.add_edge((x, y), (x + 1, y), length=1.0)
            if y < h and min(t[y, i] for i in (x - 1, x) if 0 <= i < w) < ob:
                g.add_edge((x, y), (x, y + 1), length=1.0)
            if x < w and y < h and t[y, x] < ob:
                g.add_edge((x, y), (x + 1, y + 1), length=math.sqrt(2))
                g.add_edge((x + 1, y), (x, y + 1), length=math.sqrt(2))
    return g


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_goal_distances_are_the_corner_graph_shortest_paths(seed):
    sc = missionsim.load_scenario({"map": {"width": 14, "height": 11, "seed": seed},
                                   "vehicle": {"start": [1, 1], "goal": [12, 10]}})
    grid = grid_for(sc)
    g = corner_lengths(grid)
    d = nx.single_source_dijkstra_path_length(g, (12, 10), weight="length")
    rng = np.random.default_rng(seed)
    nodes = [n for n in d if rng.random() < 0.3]
    got = goal_distances(grid, (12, 10), nodes)
    np.testing.assert_allclose(got, [d[n] for n in nodes], rtol=1e-12)
    # a point inside a free cell, and one on an edge: the best corner plus the straight line
    free = [(i, j) for j in range(11) for i in range(14) if grid.terrain[j, i] < 1.0]
    i, j = free[len(free) // 2]
    inside = (i + 0.3, j + 0.6)
    corners = [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]
    want = min(math.dist(inside, c) + d.get(c, math.inf) for c in corners)
    assert goal_distances(grid, (12, 10), [inside])[0] == pytest.approx(want, rel=1e-12)
    on_edge = (float(i), j + 0.25)  # on the vertical line x = i: cells (i-1, j) and (i, j)
    cells = [(a, j) for a in (i - 1, i) if 0 <= a < 14 and grid.terrain[j, a] < 1.0]
    corners = {c for a, b in cells for c in [(a, b), (a + 1, b), (a, b + 1), (a + 1, b + 1)]}
    want = min(math.dist(on_edge, c) + d.get(c, math.inf) for c in corners)
    assert goal_distances(grid, (12, 10), [on_edge])[0] == pytest.approx(want, rel=1e-12)


def test_accomplished_is_one_at_the_goal_and_within_zero_one_otherwise():
    sc = missionsim.load_scenario(PAPER)
    grid = grid_for(sc)
    start, goal = sc.vehicle.start, sc.vehicle.goal
    assert accomplished(grid, start, goal, goal) == 1.0
    assert accomplished(grid, start, goal, start) == 0.0
    rng = np.random.default_rng(4)
    for p in rng.uniform([0, 0], [20, 16], size=(200, 2)):
        a = accomplished(grid, start, goal, (float(p[0]), float(p[1])))
        assert 0.0 <= a <= 1.0 or math.isnan(a)
    r = missionsim.run_mission(sc)
    assert r.summary["outcome"] == "goal_reached" and r.summary["accomplished"] == 1.0


@pytest.fixture(scope="module")
def infeasible_missions():
    """The time-optimal paper scenario with a critical fault its remaining life cannot reach:
    every replan is infeasible from the first (critical 60: the least damage to the goal, at 0.2 on
    the easiest terrain, already predicts more)."""
    out = {}
    for rule in ("accomplish", "survive", "least_cost"):
        runs = []
        for seed in range(4):
            sc = missionsim.load_scenario(PAPER).replace(**{
                "fault.critical": 60.0, "planner.when_infeasible": rule, "map.seed": 20 + seed})
            runs.append(missionsim.run_mission(sc, seed=seed))
        out[rule] = runs
    return out


def test_every_replan_of_the_study_is_infeasible(infeasible_missions):
    for rule, runs in infeasible_missions.items():
        for r in runs:
            assert (r.plans.feasible == 0).all(), rule
            assert r.summary["infeasible_replans"] == len(r.plans)
            assert (r.plans["mode"] == rule).all()
            assert r.summary["outcome"] == "end_of_life"
            assert 0.0 <= r.summary["accomplished"] < 1.0


def test_accomplish_accomplishes_more_than_least_cost(infeasible_missions):
    acc = [r.summary["accomplished"] for r in infeasible_missions["accomplish"]]
    least = [r.summary["accomplished"] for r in infeasible_missions["least_cost"]]
    assert all(a > b for a, b in zip(acc, least)), (acc, least)
    # least_cost is time-optimal here: it drives at top speed and dies early
    assert all((r.plans.speed == 0.4).all() for r in infeasible_missions["least_cost"])
    assert all((r.plans.speed == 0.2).mean() > 0.5 for r in infeasible_missions["accomplish"])


def test_survive_keeps_the_most_life(infeasible_missions):
    """"survive" takes the least FVaR first: the slowest plans; it too accomplishes more than
    least_cost.  (It does not live longer than "accomplish" here: the gentlest plan on the
    belief crosses harder true terrain; study (c) in docs/results.md compares the rules.)"""
    surv = infeasible_missions["survive"]
    least = infeasible_missions["least_cost"]
    assert all((r.plans.speed == 0.2).all() for r in surv)
    assert all(a.summary["accomplished"] > b.summary["accomplished"]
               for a, b in zip(surv, least))


def test_feasible_replans_say_so():
    r = missionsim.run_mission(missionsim.load_scenario(PAPER))
    assert (r.plans["mode"] == "feasible").all() and (r.plans.feasible > 0).all()


def test_the_rule_picks_the_least_remaining_length_at_failure_then_j():
    """By hand: three pairs, all infeasible.  Remaining length at failure v max(0, T - RUL):
    pair 0: 0.4 (50 - 20) = 12; pair 1: 0.2 (100 - 40) = 12; pair 2: 0.2 (90 - 30) = 12.
    All tie, so J decides; then the same with pair 2 failing later (RUL 60: 6)."""
    planner = types.SimpleNamespace(dt=1.0)
    T = np.array([50.0, 100.0, 90.0])
    speeds = np.array([0.4, 0.2, 0.2])
    from missionsim.planning.step import Planner

    for rul, want in (([20, 40, 30], 1), ([20, 40, 60], 2)):
        pred = types.SimpleNamespace(rul_ticks=np.array(rul), censored=np.zeros(3, bool))
        remaining = Planner.remaining_at_failure(planner, T, speeds, pred, 0.0)
        J = np.array([0.5, 0.1, 0.3])
        assert first_least([(remaining, True), (J, True)]) == want
    # a censored RUL (predicted to end before failing) leaves nothing to drive
    pred = types.SimpleNamespace(rul_ticks=np.array([-1, 10, 10]),
                                 censored=np.array([True, False, False]))
    np.testing.assert_allclose(Planner.remaining_at_failure(planner, T, speeds, pred, 0.5),
                               [0.0, 0.2 * (100 - 9.5), 0.2 * (90 - 9.5)])


def test_when_infeasible_is_validated():
    with pytest.raises(missionsim.errors.ConfigError, match="planner.when_infeasible"):
        missionsim.load_scenario({"planner": {"when_infeasible": "give_up"}})
