"""The fast path of a replan (missionsim.planning.fused: one compiled call for the plans, their
EKF prediction and the winner) plans the missions of the general path, to the bit, and applies
only to the built-in components it computes.

The general path (the plan profiles, the prognoser's ``predict``, the cost function's
``feasible`` and ``score``, ``selection.choose``) is the oracle: it is what every other
component runs, and field="reference" checks it in turn against numpy and scipy
(tests/test_strategies_agree.py).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import missionsim
from missionsim.kernel.mission import build_components
from missionsim.planning import step
from missionsim.planning.step import Planner
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief

CASES = {
    "weighted": {"cost": {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5}},
    "terrain-incremental": ({"cost": {"w_time": 0.0, "w_terrain": 1.0, "w_prognosis": 0.0},
                             "map": {"seed": 3}}, "incremental"),
    "prognosis-half-ticks": {"cost": {"w_time": 0.0, "w_terrain": 0.0, "w_prognosis": 1.0},
                             "map": {"seed": 11, "probabilities": [0.2, 0.15, 0.15, 0.1, 0.4]},
                             "vehicle": {"sensor_range": 2}, "health": {"dt": 0.5},
                             "estimator": {"method": "running_average"}},
    "unbounded": {"fault": {"bounded": False, "initial_mean": 0.05}, "map": {"seed": 5}},
    # a critical fault that no plan stays below: every replan infeasible, each rule in turn
    "accomplish": {"fault": {"critical": 0.3}, "planner": {"when_infeasible": "accomplish"}},
    "survive": {"fault": {"critical": 0.3}, "planner": {"when_infeasible": "survive"},
                "map": {"seed": 9}},
    "least-cost": {"fault": {"critical": 0.3}, "planner": {"when_infeasible": "least_cost"}},
    # the default critical fault: feasible at some replans, not at others
    "mixed": {"map": {"seed": 2}},
    # no prognosis weight: a pruned replan whose bound proves nothing hands its field to the
    # fast path (planning.pruning), which must plan as the general path does
    "time-binding": {"cost": {"w_time": 1.0, "w_terrain": 0.0, "w_prognosis": 0.0},
                     "fault": {"critical": 0.3}, "planner": {"when_infeasible": "survive"},
                     "map": {"seed": 4}},
}


def _mission(case, fused, monkeypatch):
    spec = CASES[case]
    spec, field = spec if isinstance(spec, tuple) else (spec, "auto")
    monkeypatch.setattr(step, "FUSED", fused)
    sc = missionsim.load_scenario({"name": f"fused-{case}", **spec})
    return missionsim.run_mission(sc, seed=3, field=field)


@pytest.mark.parametrize("case", sorted(CASES))
def test_fast_and_general_paths_plan_the_same_missions(case, monkeypatch):
    fast = _mission(case, True, monkeypatch)
    general = _mission(case, False, monkeypatch)
    pd.testing.assert_frame_equal(fast.plans, general.plans, check_exact=True)
    pd.testing.assert_frame_equal(fast.steps, general.steps, check_exact=True)
    a, b = dict(fast.summary), dict(general.summary)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


@pytest.mark.parametrize("case", ["weighted", "survive", "accomplish"])
def test_the_threaded_kernel_plans_as_the_one_thread_kernel(case, monkeypatch):
    """Replans with the plans' predictions split over threads (a kernel of its own, which large
    maps take) plan the missions of the one-thread kernel, to the bit."""
    from missionsim.planning import fused

    used = []
    threaded = fused.FusedReplan.__call__

    def spy(self, *args, **kwargs):
        used.append(fused.work_threads(0))
        return threaded(self, *args, **kwargs)

    one = _mission(case, True, monkeypatch)
    monkeypatch.setattr(fused, "work_threads", lambda work: 3)  # more chunks than plans, at times
    monkeypatch.setattr(fused.FusedReplan, "__call__", spy)
    many = _mission(case, True, monkeypatch)
    assert used and set(used) == {3}
    pd.testing.assert_frame_equal(one.plans, many.plans, check_exact=True)
    pd.testing.assert_frame_equal(one.steps, many.steps, check_exact=True)


def test_the_cases_reach_every_mode(monkeypatch):
    """The infeasible cases do exercise their rules (else the test above proves little)."""
    modes = {case: set(_mission(case, True, monkeypatch).plans["mode"]) for case in
             ("accomplish", "survive", "least-cost", "mixed")}
    assert modes["accomplish"] == {"accomplish"}
    assert modes["survive"] == {"survive"}
    assert modes["least-cost"] == {"least_cost"}
    mixed = _mission("mixed", True, monkeypatch).plans
    assert "feasible" in modes["mixed"]
    assert ((mixed["feasible"] > 0) & (mixed["feasible"] < mixed["candidates"])).any()


def _planner(overrides=None, field="auto"):
    sc = missionsim.load_scenario({"name": "p", **(overrides or {})})
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    return Planner(grid, sc, fm, prog, cost, field=field), Belief(grid, est), sc


@pytest.mark.parametrize("overrides,field", [
    ({"cost": {"method": "cvar"}}, "auto"),
    ({"cost": {"method": "chance"}}, "auto"),
    ({"prognosis": {"method": "particle"}}, "auto"),
    ({"planner": {"cost_to_go": "field_dstar"}}, "auto"),
    ({}, "reference"),
    ({"prognosis": {"unseen_terrain": "sampled"}}, "auto"),
])
def test_other_components_take_the_general_path(overrides, field):
    planner, _, _ = _planner(overrides, field)
    assert planner.fused is None


def test_built_in_components_take_the_fast_path():
    for field in ("dijkstra", "incremental"):
        planner, _, _ = _planner({}, field)
        assert planner.fused is not None


def test_an_unproven_pruned_replan_takes_the_fast_path(monkeypatch):
    """With w_prognosis = 0 the pruned replan runs first; where its bound fails (a binding
    critical fault), the fast path plans on its field, as the general path would."""
    calls = []
    inner = Planner._fused_step

    def spy(self, *args, **kwargs):
        calls.append(kwargs.get("fields", args[6] if len(args) > 6 else None) is not None)
        return inner(self, *args, **kwargs)

    monkeypatch.setattr(Planner, "_fused_step", spy)
    _mission("time-binding", True, monkeypatch)
    assert calls and all(calls)  # every replan: pruned first, then the fast path on its field


def test_a_replaced_linearisation_takes_the_general_path():
    """A Paris-law subclass with its own linearize is not the compiled equation's model."""
    from missionsim.health.paris import ParisLaw

    class Tweaked(ParisLaw):
        def linearize(self, mean, var, drive):
            return super().linearize(mean, var, drive)

    planner, _, sc = _planner()
    fm = Tweaked(sc.fault)
    _, prog, est, cost = build_components(sc)
    prog.model = fm
    other = Planner(planner.grid, sc, fm, prog, cost)
    assert other.fused is None


def test_the_last_prediction_is_the_prognosers():
    fast, belief, _ = _planner()
    general, belief2, _ = _planner()
    general.fused = None
    s = (3.0, 2.0)
    for b in (belief, belief2):
        b.sweep(s, 4.0)
    d1 = fast.step(s, belief, 0.25, 0.001)
    d2 = general.step(s, belief2, 0.25, 0.001)
    assert d1 == d2
    p1, p2 = fast.last_prediction, general.last_prediction
    for name in ("mean", "var", "fvar", "rul_ticks", "cvar", "exceed", "censored_fraction"):
        np.testing.assert_array_equal(getattr(p1, name), getattr(p2, name), err_msg=name)
