"""The incremental field changes nothing: missions are identical with either field."""

from __future__ import annotations

import pandas as pd
import pytest

import missionsim

CASES = [
    {"cost": {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5}},
    {"cost": {"w_time": 0.0, "w_terrain": 1.0, "w_prognosis": 0.0}, "map": {"seed": 3}},
    {"cost": {"w_time": 0.0, "w_terrain": 0.0, "w_prognosis": 1.0}, "map": {"seed": 5},
     "estimator": {"method": "running_average"}},
    {"map": {"seed": 11, "probabilities": [0.2, 0.15, 0.15, 0.1, 0.4]},
     "vehicle": {"sensor_range": 2}, "fault": {"critical": 1e9}},
    {"map": {"width": 30, "height": 25, "seed": 2}, "vehicle": {"start": [1, 1], "goal": [29, 23]},
     "cost": {"w_time": 0.5, "w_terrain": 0.5, "w_prognosis": 0.0}},
]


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
