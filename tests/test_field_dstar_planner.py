"""The Field D* option of the planner (``[planner] cost_to_go = "field_dstar"``).

- Missions reach the goal on the paper's scenarios, and the compiled and plain pipelines
  (``field="reference"``: the pure-Python field, the numpy first pieces) make the same decisions.
- Every scored plan's time and terrain cost equal an independent recomputation along its
  polyline s -> s' -> the extracted Field D* path (geometry.polyline_profile).
- A bad value is one ConfigError naming the key.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import missionsim
from missionsim.errors import ConfigError
from missionsim.kernel.mission import build_components
from missionsim.planning.fields.field_dstar_paths import extract_path
from missionsim.planning.step import Planner
from missionsim.world.geometry import polyline_profile
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"
DECISIONS = ["x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
             "feasible"]


@pytest.mark.parametrize("name", ["s1_time", "s2_terrain", "s4_weighted"])
def test_field_dstar_missions_reach_the_goal_and_match_the_plain_pipeline(name):
    sc = missionsim.load_scenario(PAPER / f"{name}.toml").replace(
        **{"planner.cost_to_go": "field_dstar"})
    fast = missionsim.run_mission(sc)
    plain = missionsim.run_mission(sc, field="reference")
    assert fast.summary["outcome"] == "goal_reached"
    pd.testing.assert_frame_equal(fast.plans[DECISIONS], plain.plans[DECISIONS], check_exact=True)
    pd.testing.assert_frame_equal(fast.plans, plain.plans, rtol=1e-9, atol=1e-12)
    assert fast.summary["config"]["planner"] == {"cost_to_go": "field_dstar",
                                                 "when_infeasible": "accomplish"}


def test_any_angle_headings_leave_the_corner_graph():
    """With time-only weights on uniform terrain the tails are straight lines, so targets off
    the 8 lattice directions win and the vehicle drives a shorter path than 8-connected."""
    sc = missionsim.load_scenario({
        "name": "open", "map": {"terrain_values": [0.35], "width": 20, "height": 16},
        "vehicle": {"start": [1, 1], "goal": [19, 8]}})
    corner = missionsim.run_mission(sc)
    field = missionsim.run_mission(sc.replace(**{"planner.cost_to_go": "field_dstar"}))
    straight = float(np.hypot(18, 7))
    assert field.summary["path_length"] < corner.summary["path_length"]
    assert field.summary["path_length"] <= straight * 1.02


def test_scored_plans_follow_the_extracted_paths_exactly():
    sc = missionsim.load_scenario({
        "name": "fd", "map": {"seed": 3, "width": 16, "height": 12},
        "vehicle": {"start": [1, 1], "goal": [14, 10]},
        "cost": {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5},
        "planner": {"cost_to_go": "field_dstar"}})
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    planner = Planner(grid, sc, fm, prog, cost)
    belief = Belief(grid, est)
    s = (5.0, 4.0)
    belief.sweep(s, sc.vehicle.sensor_range)
    planner.prepare(belief.terrain)
    nodes, tr = planner.candidates(s, belief)
    T, D, W, n_ticks, drives = planner.profiles(s, nodes, tr, belief.terrain, 0.3, 0.01,
                                                belief.changed)
    g, rate = planner.last_fields
    n = nodes.shape[0]
    rng = np.random.default_rng(0)
    for p in rng.choice(np.flatnonzero(np.isfinite(T)), size=12, replace=False):
        k, c = divmod(int(p), n)
        start = int(nodes[c, 1] * (grid.width + 1) + nodes[c, 0])
        tail = extract_path(g[k], grid.width, grid.height, belief.terrain.ravel(),
                                      grid.obstacle, rate[k], start, planner.goal_index,
                                      4 * (grid.width + grid.height))
        points = np.vstack([np.asarray(s)[None, :], tail])
        profile = polyline_profile(points, belief.terrain, planner.speeds[k])
        assert T[p] == pytest.approx(profile.time, rel=1e-12)
        assert D[p] == pytest.approx(profile.terrain_cost, rel=1e-12)
        # the ticks hold the plan's whole drive, the partial tick included
        drive = fm.drive(profile.load, profile.duration).sum()
        assert drives[p, :n_ticks[p]].sum() == pytest.approx(drive + 0.01, rel=1e-9)


def test_an_unknown_cost_to_go_is_a_config_error():
    with pytest.raises(ConfigError, match="planner.cost_to_go"):
        missionsim.load_scenario({"name": "x", "planner": {"cost_to_go": "theta_star"}})


def test_the_repaired_field_equals_the_field_from_scratch():
    """After random sequences of observations (costs rising and falling, obstacles appearing)
    the LPA* repair gives exactly the from-scratch Field D* field."""
    from missionsim.planning.fields.field_dstar import field_dstar
    from missionsim.planning.fields.field_dstar_repair import FieldDStarRepairState
    from missionsim.planning.fields.interpolation import cell_costs

    rng = np.random.default_rng(0)
    for _ in range(12):
        w, h = int(rng.integers(3, 20)), int(rng.integers(3, 16))
        truth = rng.choice([0.1, 0.35, 0.55, 0.75, 1.0], size=w * h)
        belief = np.full(w * h, 0.55)
        goal = int(rng.integers(0, (w + 1) * (h + 1)))
        repair = FieldDStarRepairState(w, h, goal, 2)
        changed = np.arange(w * h)
        for _ in range(6):
            rate = np.stack([0.2 + belief, 0.1 + belief ** 2])
            got = repair.update(cell_costs(belief, 1.0, rate), changed)
            want = field_dstar(w, h, belief, 1.0, rate, goal)
            np.testing.assert_array_equal(got, want)
            changed = rng.choice(w * h, size=int(rng.integers(1, 12)), replace=False)
            belief = belief.copy()
            belief[changed] = truth[changed]


def test_field_dstar_missions_are_the_same_repaired_or_from_scratch():
    sc = missionsim.load_scenario(PAPER / "s4_weighted.toml").replace(
        **{"planner.cost_to_go": "field_dstar"})
    a = missionsim.run_mission(sc, field="incremental")
    b = missionsim.run_mission(sc, field="dijkstra")
    pd.testing.assert_frame_equal(a.plans, b.plans, check_exact=True)
    pd.testing.assert_frame_equal(a.steps, b.steps, check_exact=True)
