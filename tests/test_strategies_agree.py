"""Every cost-to-go strategy plans the same missions.

- Through the one strategy interface, every algorithm gives the reference distances: the
  corner-graph Dijkstra and D* Lite scipy's integers exactly, the compiled Field D* field and
  its repair the pure-Python field.
- The incremental field (D* Lite) and Dijkstra from scratch give identical missions, to the bit.
- ``field="reference"`` plans with the plain numpy/scipy kernels (numpy segment traversal, the
  explicit corner graph with scipy's Dijkstra, numpy tick binning): every decision - targets, the
  points driven to, speeds - is identical to the compiled pipeline's, every number equal to
  rounding.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import missionsim
from missionsim.kernel.mission import build_components
from missionsim.planning.step import Planner
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief

CASES = [
    {"cost": {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5}},
    {"cost": {"w_time": 0.0, "w_terrain": 1.0, "w_prognosis": 0.0}, "map": {"seed": 3}},
    {"cost": {"w_time": 0.0, "w_terrain": 0.0, "w_prognosis": 1.0}, "map": {"seed": 5},
     "estimator": {"method": "running_average"}},
    {"map": {"seed": 11, "probabilities": [0.2, 0.15, 0.15, 0.1, 0.4]},
     "vehicle": {"sensor_range": 2}, "health": {"dt": 0.5}},
    {"map": {"width": 30, "height": 25, "seed": 2}, "vehicle": {"start": [1, 1], "goal": [29, 23]},
     "cost": {"w_time": 0.5, "w_terrain": 0.5, "w_prognosis": 0.0}},
]
DECISIONS = ["x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
             "feasible"]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_incremental_and_dijkstra_missions_are_identical(case):
    sc = missionsim.load_scenario({"name": "modes", **CASES[case]})
    a = missionsim.run_mission(sc, field="incremental")
    b = missionsim.run_mission(sc, field="dijkstra")
    sa, sb = dict(a.summary), dict(b.summary)
    sa.pop("wall_time_s"), sb.pop("wall_time_s")
    assert sa == sb
    pd.testing.assert_frame_equal(a.steps, b.steps, check_exact=True)
    pd.testing.assert_frame_equal(a.plans, b.plans, check_exact=True)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_compiled_and_plain_pipelines_plan_the_same_missions(case):
    sc = missionsim.load_scenario({"name": "ref", **CASES[case]})
    fast = missionsim.run_mission(sc)
    plain = missionsim.run_mission(sc, field="reference")
    pd.testing.assert_frame_equal(fast.plans[DECISIONS], plain.plans[DECISIONS], check_exact=True)
    pd.testing.assert_frame_equal(fast.plans, plain.plans, rtol=1e-9, atol=1e-12)
    pd.testing.assert_frame_equal(fast.steps, plain.steps, rtol=1e-9, atol=1e-12)
    for key, value in fast.summary.items():
        if key in ("wall_time_s", "config"):
            continue
        if isinstance(value, float):
            assert np.isclose(value, plain.summary[key], rtol=1e-9, atol=1e-12,
                              equal_nan=True), key
        else:
            assert value == plain.summary[key], key


@pytest.mark.parametrize("graph", ["corner", "field_dstar"])
@pytest.mark.parametrize("weights", [(1.0, 0.0, 0.0), (0.2, 0.3, 0.5)])
def test_every_strategy_gives_the_reference_distances(graph, weights):
    sc = missionsim.load_scenario({
        "name": "fields", "map": {"seed": 4, "width": 16, "height": 12},
        "vehicle": {"start": [1, 1], "goal": [14, 10]},
        "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
        "planner": {"cost_to_go": graph}})
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    belief = Belief(grid, est)
    planners = {f: Planner(grid, sc, fm, prog, cost, field=f)
                for f in ("dijkstra", "incremental", "reference")}
    every_node = np.arange((grid.width + 1) * (grid.height + 1), dtype=np.int64)
    for s in [(1.0, 1.0), (5.0, 4.0), (9.5, 7.0), (13.0, 9.0), (6.0, 10.0)]:
        belief.sweep(s, sc.vehicle.sensor_range)
        dist = {}
        for f, planner in planners.items():
            if planner.scales is None:
                planner.prepare(belief.terrain)
            cells, changed = planner.window.cells(belief.terrain, belief.changed)
            dist[f] = planner.strategy.distances(cells, changed, s, every_node)
        assert type(planners["reference"].strategy).reference
        if graph == "corner":  # exact integers
            np.testing.assert_array_equal(dist["dijkstra"], dist["reference"])
            np.testing.assert_array_equal(dist["incremental"], dist["reference"])
        else:
            np.testing.assert_array_equal(dist["incremental"], dist["dijkstra"])
            np.testing.assert_allclose(dist["dijkstra"], dist["reference"], rtol=1e-12, atol=0)
