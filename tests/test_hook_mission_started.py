"""Hook ``missionsim_mission_started``: called once per mission, before the first tick."""

from __future__ import annotations

import missionsim
from missionsim.hookspecs import hookimpl


class Started:
    def __init__(self):
        self.seen = []

    @hookimpl
    def missionsim_mission_started(self, mission):
        self.seen.append((mission.seed, mission.env.now, len(mission.health.rows),
                          mission.scenario.name, type(mission.prognoser).__name__,
                          mission.fault_model.name, mission.grid.width))
        mission.store["started"] = True


def test_called_once_before_anything_runs(missionsim_use, missionsim_small_scenario):
    obs = Started()
    missionsim_use(obs)
    sc = missionsim_small_scenario()
    missionsim.run_mission(sc, seed=4)
    missionsim.run_mission(sc, seed=5)
    assert obs.seen == [(4, 0, 0, "small", "EKFPrognoser", "paris", 10),
                        (5, 0, 0, "small", "EKFPrognoser", "paris", 10)]


def test_a_mission_without_observers_builds_no_context(monkeypatch, missionsim_small_scenario):
    from missionsim.kernel import mission as kernel

    built = []
    monkeypatch.setattr(kernel, "MissionContext", lambda *a, **k: built.append(a))
    result = missionsim.run_mission(missionsim_small_scenario())
    assert result.summary["outcome"] == "goal_reached" and built == []
