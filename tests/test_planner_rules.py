"""The decision rules of a replan (SPEC 2.4 steps 5-6): feasibility, its fallback, min-max
normalisation and the deterministic tie-break."""

from __future__ import annotations

import types

import numpy as np

import missionsim
from missionsim.planning.costs import WeightedCost, minmax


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
    # the SPEC default critical 500 binds the time-optimal vehicle at the start of the paper map
    sc = missionsim.load_scenario("scenarios/paper/s1_time.toml").replace(**{"fault.critical": 500.0})
    plans = missionsim.run_mission(sc).plans
    feasible = plans[plans.feasible > 0]
    assert len(feasible) > 0
    assert (feasible.plan_fvar < 500.0).all()
    assert (plans.speed < 0.4).any()  # top speed was ruled out at least once


def test_all_infeasible_falls_back_to_least_cost():
    sc = _scenario(**{"fault.critical": 1e-3, "fault.initial_var": 0.0, "cost.w_time": 1.0})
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
