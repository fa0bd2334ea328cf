"""The UKF plugin: its vectorised prediction is filterpy's, it keeps the prognoser contract."""

from __future__ import annotations

import numpy as np
import pytest

import missionsim
from missionsim import plugins, testing
from missionsim.health.exponential import ExponentialDegradation
from missionsim.health.paris import ParisLaw

ukf = pytest.importorskip("missionsim_ukf")


def build(mean0=5.0, var0=0.05, **prognosis):
    cfg = testing.fault_config(ParisLaw, initial_mean=mean0, initial_var=var0, critical=1e12)
    sc = testing.scenario_for(cfg, ukf.UKFPrognoser,
                              **{f"prognosis.{k}": v for k, v in prognosis.items()})
    model = ParisLaw(cfg)
    return model, ukf.UKFPrognoser(model, sc)


@pytest.mark.parametrize("mean0,var0", [(0.0, 0.01), (5.0, 0.05)])
@pytest.mark.parametrize("alpha,beta,kappa", [(1.0, 0.0, 2.0), (0.5, 2.0, 1.0)])
def test_vectorised_prediction_is_filterpys_predict_step(mean0, var0, alpha, beta, kappa):
    """Oracle: filterpy's own UnscentedKalmanFilter.predict, one plan at a time."""
    model, prog = build(mean0, var0, sigma_alpha=alpha, sigma_beta=beta, sigma_kappa=kappa)
    rng = np.random.default_rng(1)
    drives = rng.uniform(0.0, 2.0, (4, 30))
    n_ticks = np.array([30, 1, 12, 25])
    pred = prog.predict(drives, n_ticks)
    for k in range(4):
        _, ref = build(mean0, var0, sigma_alpha=alpha, sigma_beta=beta, sigma_kappa=kappa)
        for t in range(n_ticks[k]):
            ref.predict_tick(drives[k, t])
        assert pred.mean[k] == pytest.approx(ref.mean, rel=1e-10, abs=1e-12)
        assert pred.var[k] == pytest.approx(ref.var, rel=1e-10)


@pytest.mark.parametrize("fault_model", [ParisLaw, ExponentialDegradation],
                         ids=["paris", "exponential"])
def test_contract(fault_model):
    testing.check_prognoser(ukf.UKFPrognoser, fault_model)


def test_discovered_through_its_entry_point_and_blockable(monkeypatch):
    plugins.reset()
    assert plugins.registry().owners[("prognoser", "ukf")] == "missionsim_ukf"
    monkeypatch.setenv("MISSIONSIM_BLOCK_PLUGINS", "missionsim_ukf")
    plugins.reset()
    try:
        assert "ukf" not in plugins.available_names("prognoser")
    finally:
        monkeypatch.delenv("MISSIONSIM_BLOCK_PLUGINS")
        plugins.reset()


def test_a_mission_runs_with_it(missionsim_small_scenario):
    sc = missionsim_small_scenario(**{"prognosis.method": "ukf", "prognosis.sigma_kappa": 1.0,
                                      "cost.w_time": 0.5, "cost.w_prognosis": 0.5})
    result = missionsim.run_mission(sc)
    assert result.summary["outcome"] == "goal_reached"
    assert result.summary["config"]["prognosis"]["sigma_kappa"] == 1.0
    assert np.isfinite(result.plans.plan_fvar).all()
