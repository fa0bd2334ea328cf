"""Hook ``missionsim_mission_finished``: observers add scalar columns to the mission summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

import missionsim
from missionsim.errors import PluginError
from missionsim.hookspecs import hookimpl
from missionsim.mission_files import write_mission


class MaxSpeed:
    @hookimpl
    def missionsim_tick(self, mission, tick):
        store = mission.store
        store["top"] = max(store.get("top", 0.0), tick.speed)

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"top_speed": mission.store["top"], "slow": np.bool_(mission.store["top"] < 0.3),
                "double_steps": 2 * summary["travel_steps"], "nothing": None}


class Returns:
    def __init__(self, columns):
        self.columns = columns

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return self.columns


def test_columns_are_merged_into_the_summary_and_its_file(missionsim_use,
                                                         missionsim_small_scenario, tmp_path):
    missionsim_use(MaxSpeed(), Returns(None))
    result = missionsim.run_mission(missionsim_small_scenario())
    s = result.summary
    assert s["top_speed"] == result.steps.speed.max()
    assert s["slow"] is bool(s["top_speed"] < 0.3)  # numpy scalars become plain ones
    assert s["double_steps"] == 2 * s["travel_steps"] and s["nothing"] is None
    assert list(s)[-1] == "config"  # the resolved scenario stays last
    written = json.loads((write_mission(result, tmp_path) / "summary.json").read_text())
    assert written["top_speed"] == s["top_speed"]


@pytest.mark.parametrize("columns,message", [
    ({"outcome": 1}, "clashes with a built-in summary key"),
    ({"x": [1, 2]}, "must be a scalar"),
    ({3: 1.0}, "names must be strings"),
    ([("x", 1)], "must return a dict"),
])
def test_bad_columns_are_plugin_errors(missionsim_use, missionsim_small_scenario, columns,
                                       message):
    missionsim_use(Returns(columns))
    with pytest.raises(PluginError, match=message):
        missionsim.run_mission(missionsim_small_scenario())


def test_two_observers_may_not_claim_one_column(missionsim_use, missionsim_small_scenario):
    missionsim_use(Returns({"a": 1}), Returns({"a": 2}))
    with pytest.raises(PluginError, match="clashes with the column of plugin"):
        missionsim.run_mission(missionsim_small_scenario())


def test_columns_reach_a_campaigns_rows(monkeypatch, tmp_path):
    """Through MISSIONSIM_PLUGINS in every worker: one column per observer column."""
    from campaign_kit import write_campaign

    from missionsim import plugins

    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_observer_plugin")
    plugins.reset()
    try:
        path = write_campaign(tmp_path / "camp", '[[case]]\nname = "time"\n"cost.w_time" = 1.0\n',
                              replications=2, maps=2)
        runs = missionsim.run_campaign(path, workers=2, out=tmp_path / "out", progress="quiet")
    finally:
        plugins.reset()
    assert (runs.status == "ok").all() and len(runs) == 2
    assert (runs.top_speed == 0.4).all()  # time-optimal: the top speed throughout
    assert (runs.replans_seen == runs.replans).all()
