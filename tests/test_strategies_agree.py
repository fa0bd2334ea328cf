"""The speed work changes no mission.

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
            assert np.isclose(value, plain.summary[key], rtol=1e-9, atol=1e-12), key
        else:
            assert value == plain.summary[key], key
