"""The decision rules of a replan (docs/reference.md §2.4 steps 5-6): feasibility, its fallback, min-max
normalisation and the deterministic tie-break (J, then the plan's weighted edge cost, then the
earlier speed, then the lower node index)."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

import missionsim
from missionsim.planning.costs import WeightedCost, minmax
from missionsim.planning.selection import TIE, first_least


def _scenario(**over):
    data = {"name": "rules", "seed": 3, "map": {"seed": 4}}
    sc = missionsim.load_scenario(data)
    return sc.replace(**over) if over else sc


def test_minmax_by_hand():
    np.testing.assert_allclose(minmax(np.array([2.0, 4.0, 3.0])), [0.0, 1.0, 0.5])
    np.testing.assert_array_equal(minmax(np.array([7.0, 7.0, 7.0])), [0.0, 0.0, 0.0])


def test_weighted_score_by_hand():
    cost = WeightedCost(types.SimpleNamespace(w_time=0.2, w_terrain=0.3, w_prognosis=0.5))
    T = np.array([10.0, 20.0, 15.0])
    D = np.array([3.0, 1.0, 2.0])
    P = np.array([50.0, 50.0, 50.0])  # equal for all: contributes 0
    np.testing.assert_allclose(cost.score(T, D, P), [0.3, 0.2, 0.1 + 0.15])


def test_constraint_binds_then_only_feasible_plans_win():
    # the default critical 500 binds the time-optimal vehicle at the start of the paper map
    sc = missionsim.load_scenario("scenarios/paper/s1_time.toml").replace(**{"fault.critical": 500.0})
    plans = missionsim.run_mission(sc).plans
    feasible = plans[plans.feasible > 0]
    assert len(feasible) > 0
    assert (feasible.plan_fvar < 500.0).all()
    assert (plans.speed < 0.4).any()  # top speed was ruled out at least once


def test_all_infeasible_falls_back_to_least_cost():
    sc = _scenario(**{"fault.critical": 1e-3, "fault.initial_var": 0.0, "cost.w_time": 1.0,
                      "planner.when_infeasible": "least_cost"})
    result = missionsim.run_mission(sc)
    plans = result.plans
    # the true fault starts at 0, but a 1e-3 critical is below every predicted quantile
    assert result.summary["infeasible_replans"] == (plans.feasible == 0).sum() > 0
    infeasible = plans[plans.feasible == 0]
    # with time weight 1 the least-cost plan of all is the fastest
    assert (infeasible.speed == 0.4).all()


def test_terrain_only_ties_go_to_the_first_speed():
    sc = _scenario(**{"cost.w_time": 0.0, "cost.w_terrain": 1.0, "vehicle.speeds": [0.3, 0.2, 0.4],
                      "fault.critical": 1e9})  # with 500 the 0.3 plans are infeasible at first
    plans = missionsim.run_mission(sc).plans
    assert (plans.speed == 0.3).all()


def test_tie_between_nodes_goes_to_lower_index():
    # an empty uniform map, the goal straight up: with terrain weight 1 the plans to (x, y+1)
    # ... all collinear nodes towards the goal cost the same; the lowest index wins
    sc = missionsim.load_scenario({
        "name": "ties", "map": {"width": 6, "height": 6, "terrain_values": [0.5]},
        "vehicle": {"start": [3, 0], "goal": [3, 6], "sensor_range": 2},
        "cost": {"w_time": 0.0, "w_terrain": 1.0, "w_prognosis": 0.0},
        "fault": {"critical": 1e9}})
    plans = missionsim.run_mission(sc).plans
    first = plans.iloc[0]
    # candidates (3, 1) and (3, 2) tie on the straight line; (3, 1) has the lower index
    assert (first.target_x, first.target_y) == (3.0, 1.0)
    assert (plans.exec_x == 3.0).all()


def test_first_least_by_hand():
    J = np.array([0.3, 0.1, 0.1 + 0.5 * TIE, 0.1, 0.7])
    W = np.array([1.0, 5.0, 2.0, 2.0, 0.0])
    assert first_least([(J, True)]) == 1                   # the first within the tolerance
    assert first_least([(J, True), (W, False)]) == 2       # J ties: the least weight, first
    W2 = np.array([1.0, 2.0 * (1 + 0.5 * TIE), 2.0, 2.0, 0.0])
    assert first_least([(J, True), (W2, False)]) == 1      # weights within TIE tie too
    # a relative key keeps tiny weights apart (a zero-cost map weighs in quantum units)
    w_small = np.array([5e-13, 4e-13, 4e-13])
    assert first_least([(np.zeros(3), True), (w_small, False)]) == 1


def _flat_map(start, goal, **over):
    """Zero-cost terrain and a zero guess: terrain-only J is 0 for every pair."""
    return missionsim.load_scenario({
        "name": "flat", "map": {"width": 16, "height": 11, "terrain_values": [0.0]},
        "vehicle": {"start": list(start), "goal": list(goal)},
        "cost": {"w_time": 0.0, "w_terrain": 1.0, "w_prognosis": 0.0},
        "estimator": {"guess": 0.0}, "fault": {"critical": 1e9},
        "limits": {"max_steps": 3000}, **over})


@pytest.mark.parametrize("start,goal", [((1, 1), (14, 10)), ((0, 10), (15, 0)), ((3, 5), (12, 5))])
def test_no_shuttle_on_zero_cost_terrain(start, goal):
    """Every J ties at 0; the node index alone once sent the vehicle to the candidate behind it
    and back until step_limit.  The plan's weighted edge cost (each quantised edge weighs at
    least one unit) breaks the tie toward the goal: it arrives, never revisits a replanning
    point and drives no more than the octile distance."""
    result = missionsim.run_mission(_flat_map(start, goal))
    assert result.summary["outcome"] == "goal_reached"
    points = list(zip(result.plans.x, result.plans.y))
    assert len(points) == len(set(points))
    dx, dy = abs(goal[0] - start[0]), abs(goal[1] - start[1])
    octile = max(dx, dy) + (math.sqrt(2) - 1) * min(dx, dy)
    assert result.summary["path_length"] <= 1.15 * max(octile, math.dist(start, goal))
    assert (result.plans.cost == 0.0).all()  # the ties were real


def test_ties_on_j_go_to_the_least_weighted_edge_cost():
    """Prognosis-only weights with a fault that cannot grow (no load drive): P is flat, J = 0 for
    every pair.  The winner is the pair whose plan weighs least in the field, not the lowest
    node index."""
    sc = _scenario(**{"cost.w_time": 0.0, "cost.w_prognosis": 1.0, "fault.p1": 1e-300,
                      "fault.process_var": 0.0, "fault.initial_var": 0.0,
                      "health.measurement_var": 1e-6, "fault.critical": 1e9})
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert (result.plans.cost == 0.0).all()
    points = list(zip(result.plans.x, result.plans.y))
    assert len(points) == len(set(points))
