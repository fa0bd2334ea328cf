"""Hook ``missionsim_tick``: one call per recorded health tick, with the steps row and drive."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim.hookspecs import hookimpl
from missionsim.kernel.records import STEP_COLUMNS


class Ticks:
    def __init__(self):
        self.ticks = []

    @hookimpl
    def missionsim_tick(self, mission, tick):
        self.ticks.append(tick)


def test_every_tick_once_with_its_row(missionsim_use, missionsim_small_scenario):
    obs = Ticks()
    missionsim_use(obs)
    result = missionsim.run_mission(missionsim_small_scenario(**{"cost.w_time": 0.5,
                                                                 "cost.w_prognosis": 0.5}))
    steps = result.steps
    assert [t.number for t in obs.ticks] == list(range(len(steps)))
    for column in STEP_COLUMNS:
        np.testing.assert_array_equal([getattr(t, column) for t in obs.ticks], steps[column])
    # the drives of the ticks add up to the mission's damage (summed leg by leg by the vehicle)
    assert obs.ticks[0].drive == 0.0
    assert sum(t.drive for t in obs.ticks) == pytest.approx(result.summary["damage"], rel=1e-9)


def test_a_tick_observer_does_not_change_the_mission(missionsim_use, missionsim_small_scenario):
    sc = missionsim_small_scenario()
    plain = missionsim.run_mission(sc)
    missionsim_use(Ticks())
    watched = missionsim.run_mission(sc)
    assert plain.steps.equals(watched.steps) and plain.plans.equals(watched.plans)
