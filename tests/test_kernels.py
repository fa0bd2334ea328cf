"""Compiled kernels agree with their plain references."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim.config import FaultConfig
from missionsim.health.ekf import ekf_predict, ekf_predict_reference
from missionsim.health.paris import ParisLaw
from missionsim.kernel.mission import build_components
from missionsim.planning.step import Planner
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief

WEIGHTS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.2, 0.3, 0.5)]


def _planner(map_seed, weights, estimator="fixed"):
    sc = missionsim.load_scenario({
        "name": "k", "map": {"seed": map_seed, "width": 16, "height": 12,
                             "probabilities": [0.2, 0.2, 0.2, 0.1, 0.3]},
        "vehicle": {"start": [1, 1], "goal": [14, 10]},
        "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
        "estimator": {"method": estimator}})
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    planner = Planner(grid, sc, fm, prog, cost)
    return planner, Belief(grid, est)


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("map_seed", [0, 1, 2])
def test_compiled_fields_equal_scipy(map_seed, weights):
    planner, belief = _planner(map_seed, weights)
    rng = np.random.default_rng(map_seed)
    for _ in range(4):
        belief.sweep((float(rng.integers(0, 17)), float(rng.integers(0, 13))), 4)
        planner.scales = planner._scales(belief.terrain)
        g = planner.graph
        costs = g.edge_weights(belief.terrain, planner.grid.obstacle, planner.speeds,
                               planner.cost_fn, planner.fault_model, planner.scales)
        dist, next_hop = g.solve(costs.weight, planner.goal_index)
        ref = g.fields(belief.terrain, planner.grid.obstacle, planner.goal_index, planner.speeds,
                       planner.cost_fn, planner.fault_model, planner.scales)
        for k, field in enumerate(ref):
            np.testing.assert_array_equal(np.isfinite(dist[k]), np.isfinite(field.cost))
            fin = np.isfinite(field.cost)
            np.testing.assert_allclose(dist[k][fin], field.cost[fin], rtol=1e-12, atol=1e-12)
            # the compiled next hops form a tree whose costs add up to the field
            nodes = np.flatnonzero(fin & (next_hop[k] >= 0))
            hop = next_hop[k][nodes]
            eids = g.edges_between(nodes, hop)
            np.testing.assert_allclose(dist[k][nodes], dist[k][hop] + costs.weight[k, eids],
                                       rtol=1e-12)


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("state", [((1.0, 1.0), 0.0, 0.0), ((6.5, 4.0), 0.37, 0.02),
                                   ((9.0, 7.25), 0.999, 1.3), ((13.0, 9.0), 0.5, 0.0)])
def test_compiled_profiles_equal_reference(weights, state):
    planner, belief = _planner(3, weights, estimator="running_average")
    position, phase, partial = state
    belief.sweep((1.0, 1.0), 4)
    belief.sweep(position, 4)
    planner.scales = planner._scales(belief.terrain)
    nodes, tr = planner.candidates(position, belief)
    T, D, n, drives = planner.profiles(nodes, tr, belief.terrain, phase, partial)
    T0, D0, n0, drives0 = planner.profiles_reference(nodes, tr, belief.terrain, phase, partial)
    np.testing.assert_array_equal(np.isfinite(T), np.isfinite(T0))
    ok = np.isfinite(T0)
    np.testing.assert_allclose(T[ok], T0[ok], rtol=1e-12)
    np.testing.assert_allclose(D[ok], D0[ok], rtol=1e-12)
    np.testing.assert_array_equal(n[ok], n0[ok])
    np.testing.assert_allclose(drives[ok], drives0[ok], rtol=1e-9, atol=1e-10)
    # every plan's tick drives add up to its whole drive, the partial tick included
    assert np.all(drives[ok].sum(axis=1) >= partial - 1e-12)


@pytest.mark.parametrize("state", [(0.0, 0.01), (-1.0, 0.005), (5.0, 0.1), (0.0, 0.0)])
def test_compiled_ekf_prediction_equals_reference(state):
    model = ParisLaw(FaultConfig(critical=300.0))
    rng = np.random.default_rng(7)
    drives = rng.uniform(0.0, 2.5, size=(150, 120))
    n_ticks = rng.integers(1, 121, size=150)
    a = ekf_predict(model, *state, drives, n_ticks, 1.645)
    b = ekf_predict_reference(model, *state, drives, n_ticks, 1.645)
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.var, b.var, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(a.rul_ticks, b.rul_ticks)
