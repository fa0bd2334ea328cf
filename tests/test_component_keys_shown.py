"""A component's keys are shown only where the component has them: runs.parquet leaves a key
empty for a run whose component has no such key, and a resolved scenario (summary.json's
``config``) lists p1, p2, p3 only for a fault model that uses them."""

from __future__ import annotations

import math

import pytest
from campaign_kit import TINY_SCENARIO, write_campaign

import missionsim

CHANCE_BASE = TINY_SCENARIO + """\
[cost]
method = "chance"
w_time = 0.5
w_prognosis = 0.5
epsilon = 0.1
"""


def test_runs_table_leaves_a_key_empty_where_the_runs_component_has_none(tmp_path):
    body = ('[[case]]\nname = "base"\n'
            '[[case]]\nname = "weighted"\n"cost.method" = "weighted"\n'
            '[[case]]\nname = "tighter"\n"cost.epsilon" = 0.2\n'
            '[[case]]\nname = "exponential"\n"fault.model" = "exponential"\n'
            '[[case]]\nname = "paris-p1"\n"fault.p1" = 6e-5\n')
    path = write_campaign(tmp_path / "camp", body, replications=1, maps=None,
                          scenario=CHANCE_BASE)
    runs = missionsim.run_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
    assert (runs.status == "ok").all(), runs.error.tolist()
    by = runs.set_index("case")
    assert by.loc["base", "cost.epsilon"] == 0.1  # the base's value, not overridden
    assert by.loc["tighter", "cost.epsilon"] == 0.2
    assert math.isnan(by.loc["weighted", "cost.epsilon"])  # weighted has no epsilon
    assert by.loc["weighted", "cost.method"] == "weighted"
    assert by.loc["base", "fault.p1"] == 5e-5 and by.loc["paris-p1", "fault.p1"] == 6e-5
    assert math.isnan(by.loc["exponential", "fault.p1"])  # the exponential model has no p1


@pytest.mark.parametrize("model,listed", [("paris", True), ("exponential", False),
                                          ("battery", False)])
def test_a_resolved_scenario_lists_p1_to_p3_for_a_model_that_uses_them(model, listed):
    sc = missionsim.load_scenario({"fault": {"model": model, "critical": 100.0}})
    fault = sc.to_dict()["fault"]
    assert ({"p1", "p2", "p3"} <= set(fault)) is listed
    assert not listed or fault["p1"] == 5e-5
    assert {"initial_mean", "process_var", "critical"} <= set(fault)


def test_a_p1_the_model_ignores_still_carries_over_to_a_model_that_uses_it():
    sc = missionsim.load_scenario({"fault": {"model": "exponential", "p1": 7e-5}})
    assert "p1" not in sc.to_dict()["fault"]
    assert sc.replace(**{"fault.model": "paris"}).fault.p1 == 7e-5
    again = missionsim.load_scenario(sc.to_dict())  # the saved config runs the same mission
    assert again.to_dict() == sc.to_dict()
