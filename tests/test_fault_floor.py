"""The physical floor (docs/reference.md §2.5): a crack or a fade never goes below 0 — not the truth on any
tick, not the particles, not the estimates — for every fault model and prognoser; and
``fault.bounded = false`` keeps the paper's literal equation, which lets it go negative."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import missionsim
from missionsim import plugins

MODELS = {"paris": {}, "exponential": {}, "battery": {"fault.critical": 20.0},
          "forman": {}}
PROGNOSERS = {"ekf": {}, "particle": {"prognosis.particles": 300}, "ukf": {}}
INSTALLED = {"forman": "missionsim_forman", "ukf": "missionsim_ukf"}


def _available(name: str) -> bool:
    return name not in INSTALLED or importlib.util.find_spec(INSTALLED[name]) is not None


@pytest.mark.parametrize("prognoser", sorted(PROGNOSERS))
@pytest.mark.parametrize("model", sorted(MODELS))
def test_no_fault_below_the_floor_on_any_tick(model, prognoser, missionsim_small_scenario):
    if not (_available(model) and _available(prognoser)):
        pytest.skip(f"the {model}/{prognoser} plugin package is not installed")
    assert model in plugins.available_names("fault_model")
    held = 0
    for seed in range(4):  # half the initial draws and many early ticks land on the floor
        sc = missionsim_small_scenario(**{"fault.model": model, "prognosis.method": prognoser,
                                          "seed": seed, **MODELS[model], **PROGNOSERS[prognoser]})
        r = missionsim.run_mission(sc)
        steps = r.steps
        assert (steps.fault_true >= 0.0).all(), (model, prognoser, steps.fault_true.min())
        assert (steps.fault_mean >= 0.0).all(), (model, prognoser, steps.fault_mean.min())
        assert (steps.fault_var >= 0.0).all()
        assert (r.plans.plan_fvar >= 0.0).all()
        held += int((steps.fault_true == 0.0).sum())
    assert held > 0, "the floor was never reached: the test would not see a missing hold"


def test_the_unbounded_equation_lets_the_fault_go_negative():
    """The paper's literal f + K max(f, 0)^p2 + w: with this noise seed the true fault walks
    below zero early and never grows again (so the default holds it at 0)."""
    sc = missionsim.load_scenario("scenarios/paper/s2_terrain.toml")
    literal = missionsim.run_mission(sc.replace(**{"fault.bounded": False}), seed=1)
    held = missionsim.run_mission(sc, seed=1)
    assert literal.summary["fault_eom_true"] < -0.5
    assert (literal.steps.fault_true < 0).mean() > 0.5
    assert held.summary["fault_eom_true"] > 50.0
    assert literal.summary["config"]["fault"]["bounded"] is False
    assert held.summary["config"]["fault"]["bounded"] is True
    # the same map and path (terrain-only planning does not look at the fault)
    np.testing.assert_array_equal(literal.plans[["exec_x", "exec_y"]], held.plans[["exec_x",
                                                                                   "exec_y"]])
