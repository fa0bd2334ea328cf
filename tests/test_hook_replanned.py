"""Hook ``missionsim_replanned``: one call per replan, with its plans.parquet row."""

from __future__ import annotations

import missionsim
from missionsim.hookspecs import hookimpl


class Replans:
    def __init__(self):
        self.plans = []

    @hookimpl
    def missionsim_replanned(self, mission, plan):
        # the vehicle has not yet moved: it is still where the plan was made
        self.plans.append((plan, mission.vehicle.position, mission.env.now))


def test_every_replan_once_with_its_decision(missionsim_use, missionsim_small_scenario):
    obs = Replans()
    missionsim_use(obs)
    result = missionsim.run_mission(missionsim_small_scenario(**{"cost.w_time": 0.3,
                                                                 "cost.w_prognosis": 0.7}))
    plans = result.plans
    assert [p.number for p, _, _ in obs.plans] == list(range(len(plans)))
    for (plan, position, now), (_, row) in zip(obs.plans, plans.iterrows()):
        d = plan.decision
        assert plan.t == row.t == now and plan.position == (row.x, row.y) == position
        assert (d.target, d.execute_to, d.speed) == ((row.target_x, row.target_y),
                                                      (row.exec_x, row.exec_y), row.speed)
        assert (d.plan_fvar, d.plan_rul, d.cost) == (row.plan_fvar, row.plan_rul, row.cost)
