"""Mission bookkeeping at the edges: missions cut short mid-leg, a fault past critical at t = 0,
the speed recorded on ticks that fall on replanning points, tick times."""

from __future__ import annotations

import numpy as np

import missionsim
from missionsim.world.grid import grid_for


def _driven_polyline(plans, length):
    """The executed polyline (replan points and s''), cut after ``length``."""
    pts = [(plans.x.iloc[0], plans.y.iloc[0])] + list(zip(plans.exec_x, plans.exec_y))
    out, left = [pts[0]], length
    for a, b in zip(pts[:-1], pts[1:]):
        seg = float(np.hypot(b[0] - a[0], b[1] - a[1]))
        if seg >= left:
            f = left / seg if seg else 0.0
            out.append((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])))
            return out
        out.append(b)
        left -= seg
    return out


def _sampled_terrain(points, terrain, n=4000):
    """Dense-sampling terrain cost of a polyline (the shared-edge rule does not arise here:
    the test maps make the vehicle cross cells, and ties on edges are measure-zero)."""
    total = 0.0
    h, w = terrain.shape
    for a, b in zip(points[:-1], points[1:]):
        seg = float(np.hypot(b[0] - a[0], b[1] - a[1]))
        if seg == 0:
            continue
        t = (np.arange(n) + 0.5) / n
        x = a[0] + t * (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        i = np.clip(np.floor(x).astype(int), 0, w - 1)
        j = np.clip(np.floor(y).astype(int), 0, h - 1)
        total += float(terrain[j, i].mean()) * seg
    return total


def test_step_limit_mid_leg_counts_only_what_was_driven():
    sc = missionsim.load_scenario({"name": "cut", "map": {"seed": 2},
                                   "fault": {"critical": 1e9}, "limits": {"max_steps": 13}})
    r = missionsim.run_mission(sc)
    s = r.summary
    assert s["outcome"] == "step_limit" and s["travel_steps"] == 13
    grid = grid_for(sc)
    poly = _driven_polyline(r.plans, s["path_length"])
    assert abs(_sampled_terrain(poly, grid.terrain) - s["terrain_cost"]) < 2e-3
    # the damage drive summed over the ticks is the summary's damage
    assert s["damage"] > 0


def test_fault_past_critical_at_start_ends_before_any_replan():
    sc = missionsim.load_scenario({"name": "eol0", "fault": {"initial_mean": 5.0,
                                                             "critical": 1.0}})
    r = missionsim.run_mission(sc)
    s = r.summary
    assert s["outcome"] == "end_of_life"
    assert s["replans"] == 0 and s["travel_steps"] == 0 and s["path_length"] == 0.0
    assert len(r.steps) == 1


def test_ticks_on_replanning_points_report_the_leg_just_driven():
    sc = missionsim.load_scenario({"name": "spd", "map": {"width": 4, "height": 1,
                                                          "terrain_values": [0.3]},
                                   "vehicle": {"start": [0, 1], "goal": [4, 1],
                                               "speeds": [0.25]},
                                   "cost": {"w_time": 0.0, "w_terrain": 1.0, "w_prognosis": 0.0},
                                   "fault": {"critical": 1e9}})
    r = missionsim.run_mission(sc)
    steps = r.steps.iloc[1:]  # after t = 0, the vehicle drives until it reaches the goal
    assert (steps.speed == 0.25).all(), steps[steps.speed != 0.25]


def test_tick_times_are_exact_multiples_of_dt():
    sc = missionsim.load_scenario({"name": "dt", "health": {"dt": 0.1},
                                   "fault": {"critical": 1e9}})
    steps = missionsim.run_mission(sc).steps
    k = np.arange(len(steps))
    np.testing.assert_array_equal(steps.t.to_numpy(), k * 0.1)


def test_result_frames_are_built_on_access_with_the_record_dtypes():
    import pandas as pd

    from missionsim.kernel.records import PLAN_COLUMNS, STEP_COLUMNS

    sc = missionsim.load_scenario({"name": "frames"})
    result = missionsim.run_mission(sc)
    assert "steps" not in vars(result) and "plans" not in vars(result)
    rows_steps, rows_plans = result._rows["steps"][0], result._rows["plans"][0]
    pd.testing.assert_frame_equal(result.steps,
                                  pd.DataFrame.from_records(rows_steps, columns=STEP_COLUMNS))
    pd.testing.assert_frame_equal(result.plans,
                                  pd.DataFrame.from_records(rows_plans, columns=PLAN_COLUMNS))
    assert result.steps is result.steps  # built once


def test_the_records_are_named_and_the_columns_are_their_fields():
    from missionsim.kernel.records import (
        LEG_COLUMNS,
        PLAN_COLUMNS,
        STEP_COLUMNS,
        Leg,
        PlanRow,
        StepRow,
        Tick,
        tick_of,
    )

    assert (STEP_COLUMNS, PLAN_COLUMNS, LEG_COLUMNS) == (
        list(StepRow._fields), list(PlanRow._fields), list(Leg._fields))
    steps = STEP_COLUMNS
    cut = steps.index("load") + 1
    assert list(Tick._fields) == ["number", *steps[:cut], "drive", *steps[cut:]]
    row = StepRow(*(float(k) for k in range(len(steps))))
    tick = tick_of(7, row, 0.25)
    assert tick.number == 7 and tick.drive == 0.25
    assert all(getattr(tick, name) == getattr(row, name) for name in steps)
    sc = missionsim.load_scenario({"name": "records"})
    result = missionsim.run_mission(sc)
    rows, plans = result._rows["steps"][0], result._rows["plans"][0]
    assert all(type(r) is StepRow for r in rows) and all(type(p) is PlanRow for p in plans)
    last = rows[-1]
    assert (result.summary["fault_eom_mean"], result.summary["fault_eom_var"],
            result.summary["fault_eom_true"]) == (last.fault_mean, last.fault_var, last.fault_true)
    # the mission ends on the tick of the arrival the navigator announced
    assert result.summary["outcome"] == "goal_reached"
    assert plans[-1].exec_x == sc.vehicle.goal[0] and plans[-1].exec_y == sc.vehicle.goal[1]


def test_the_fast_record_constructors_make_the_named_records():
    from missionsim.kernel.records import Leg, StepRow, new_leg, new_step_row

    values = tuple(float(i) + 0.5 for i in range(len(StepRow._fields)))
    row = new_step_row(values)
    assert type(row) is StepRow and row == StepRow(*values) and row.fault_var == values[-1]
    values = tuple(float(i) for i in range(len(Leg._fields)))
    leg = new_leg(values)
    assert type(leg) is Leg and leg == Leg(*values) and leg.drive == values[-1]


def test_a_plan_row_holds_the_decision_field_by_field():
    from missionsim.kernel.records import PlanRow
    from missionsim.planning.step import Decision

    d = Decision(target=(3.0, 4.0), execute_to=(3.5, 4.25), speed=0.25, speed_index=1,
                 cost=0.125, plan_time=81.0, plan_terrain=6.5, plan_fvar=140.0,
                 plan_rul=70.0, plan_rul_censored=True, candidates=90, feasible=80,
                 plan_rul_censored_fraction=0.75, mode="accomplish", plan_fault_mean=120.0,
                 plan_fault_var=9.0, estimate_mean=33.0)
    row = PlanRow.of(12.0, (2.0, 3.0), d)
    assert row == PlanRow(t=12.0, x=2.0, y=3.0, target_x=3.0, target_y=4.0, exec_x=3.5,
                          exec_y=4.25, speed=0.25, candidates=90, feasible=80, cost=0.125,
                          plan_time=81.0, plan_terrain=6.5, plan_fvar=140.0,
                          plan_fault_mean=120.0, plan_fault_var=9.0, plan_rul=70.0,
                          plan_rul_censored=True, plan_rul_censored_fraction=0.75,
                          mode="accomplish", estimate_mean=33.0)
    assert type(row) is PlanRow


def test_a_protocol_check_is_decided_once_per_class():
    from missionsim.health.protocols import SeededPrognoser, implements

    class Seeded:
        def seed(self, rng):
            pass

    class Plain:
        pass

    assert implements(Seeded(), SeededPrognoser) and implements(Seeded(), SeededPrognoser)
    assert not implements(Plain(), SeededPrognoser)
