"""Hook ``missionsim_register_cost_functions``: weighted, CVaR, chance-constrained, third-party."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim import plugins, testing
from missionsim.config import CostConfig
from missionsim.errors import PluginError
from missionsim.health.base import Prediction, gaussian_extras
from missionsim.health.particle import particle_statistics
from missionsim.planning.risk import ChanceConstrainedCost, CVaRCost


def builtins():
    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    return {n: reg.get("cost_function", n) for n in reg.names("cost_function")}


def test_builtins_register_through_the_hook():
    assert sorted(builtins()) == ["chance", "cvar", "weighted"]


@pytest.mark.parametrize("name", sorted(builtins()))
def test_every_builtin_keeps_the_cost_contract(name):
    testing.check_cost_function(builtins()[name])


def heavy_and_light_tails():
    """Two plans with the same FVaR95 but a heavier tail for the first (oracle: the samples)."""
    rng = np.random.default_rng(0)
    light = rng.normal(100.0, 10.0, 20_000)
    heavy = rng.pareto(3.0, 20_000) * 20.0 + 60.0
    heavy += np.quantile(light, 0.95) - np.quantile(heavy, 0.95)  # same 95 % quantile
    f = np.stack([heavy, light])
    return f, particle_statistics(f, np.full(f.shape, -1), 0.95, 1e9)


def test_cvar_sees_the_tail_that_fvar_does_not():
    f, pred = heavy_and_light_tails()
    assert pred.fvar[0] == pytest.approx(pred.fvar[1], rel=1e-3)
    cost = CVaRCost(CostConfig(w_time=0.0, w_terrain=0.0, w_prognosis=1.0))
    P = cost.prognosis_term(pred)
    for k in range(2):  # CVaR95 is the mean of the worst 5 %
        assert P[k] == pytest.approx(np.sort(f[k])[-1000:].mean(), rel=1e-9)
    assert P[0] > P[1]
    J = cost.score(np.ones(2), np.ones(2), P)
    assert J[1] < J[0]  # the light tail wins under CVaR
    critical = 0.5 * (P[0] + P[1])
    assert list(cost.feasible(pred, critical)) == [False, True]


def test_chance_constraint_is_the_exceedance_probability():
    rng = np.random.default_rng(1)
    f = rng.normal([[90.0], [100.0], [110.0]], 5.0, (3, 50_000))
    pred = particle_statistics(f, np.full(f.shape, -1), 0.95, 105.0)
    np.testing.assert_allclose(pred.exceed, (f >= 105.0).mean(axis=1))
    cost = ChanceConstrainedCost(testing._with_defaults(CostConfig(), ChanceConstrainedCost))
    assert cost.epsilon == 0.05
    assert list(cost.feasible(pred, 105.0)) == [True, False, False]
    loose = ChanceConstrainedCost(CostConfig(params=(("epsilon", 0.5),)))
    assert list(loose.feasible(pred, 105.0)) == [True, True, False]


def test_gaussian_extras_are_the_closed_forms():
    mean, var = np.array([10.0, 50.0]), np.array([4.0, 25.0])
    ex = gaussian_extras(mean, var, 0.95, 55.0)
    rng = np.random.default_rng(2)
    samples = mean[:, None] + np.sqrt(var)[:, None] * rng.standard_normal((2, 400_000))
    q = np.quantile(samples, 0.95, axis=1)
    tail = np.array([s[s >= qk].mean() for s, qk in zip(samples, q)])
    np.testing.assert_allclose(ex["cvar"], tail, rtol=2e-3)
    np.testing.assert_allclose(ex["exceed"], (samples >= 55.0).mean(axis=1), atol=2e-3)


def test_a_risk_cost_needs_the_extra_it_uses():
    bare = Prediction(mean=np.zeros(2), var=np.ones(2), fvar=np.ones(2), rul_ticks=np.full(2, -1))
    with pytest.raises(PluginError, match="Prediction.cvar"):
        CVaRCost(CostConfig()).prognosis_term(bare)
    with pytest.raises(PluginError, match="Prediction.exceed"):
        ChanceConstrainedCost(CostConfig()).feasible(bare, 1.0)


@pytest.mark.parametrize("method,prognoser", [("cvar", "ekf"), ("cvar", "particle"),
                                              ("chance", "particle")])
def test_missions_run_with_the_risk_costs(missionsim_small_scenario, method, prognoser):
    sc = missionsim_small_scenario(**{"cost.method": method, "cost.w_time": 0.3,
                                      "cost.w_prognosis": 0.7, "prognosis.method": prognoser,
                                      "prognosis.particles": 200})
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert result.summary["config"]["cost"]["method"] == method


def test_a_binding_chance_constraint_slows_the_vehicle(missionsim_small_scenario):
    """Critical fault below what the fast plan predicts: the chance constraint with a small
    epsilon leaves only slower plans feasible; epsilon near 1 admits the fast one again."""
    base = {"cost.method": "chance", "cost.w_time": 1.0, "prognosis.method": "particle",
            "prognosis.particles": 300, "fault.critical": 1e9}
    free = missionsim.run_mission(missionsim_small_scenario(**base))
    assert (free.plans.speed == 0.4).all()  # time-optimal and unconstrained: the top speed
    fvar0 = free.plans.plan_fvar.iloc[0]
    strict = missionsim.run_mission(missionsim_small_scenario(
        **{**base, "fault.critical": 0.8 * fvar0, "cost.epsilon": 0.01}))
    assert strict.plans.speed.iloc[0] < 0.4
    assert strict.plans.feasible.iloc[0] > 0
    lax = missionsim.run_mission(missionsim_small_scenario(
        **{**base, "fault.critical": 0.8 * fvar0, "cost.epsilon": 0.99}))
    assert lax.plans.speed.iloc[0] == 0.4


def test_a_name_registered_twice_is_an_error(missionsim_use):
    from missionsim.hookspecs import hookimpl
    from missionsim.planning.costs import WeightedCost

    class Again:
        @hookimpl
        def missionsim_register_cost_functions(self, register):
            register("weighted", WeightedCost)

    with pytest.raises(PluginError, match="'weighted' is already registered by plugin "
                                          "missionsim.planning.costs"):
        missionsim_use(Again())
