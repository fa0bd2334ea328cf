"""``prognosis.method = "adaptive"``: the augmented-state EKF over (f, log p1).

Oracles: central finite differences of the transition; Monte Carlo of (f, theta) through the
exact Paris recursion; a grid posterior of log p1 whose every point's likelihood comes from a
bootstrap particle filter of the fault given that p1 (common random numbers across the grid);
the plain EKF, which the adaptive filter must equal when p1 is known.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import missionsim
from missionsim import testing
from missionsim.errors import ConfigError
from missionsim.health.adaptive import (
    AdaptivePrognoser,
    adaptive_predict,
    augmented_step,
    share_above,
    transition,
)
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.paris import ParisLaw
from missionsim.testing.common import REFERENCE_LOADS, paper_load

P1 = 5e-5  # the scenario's (the prior's) p1
Z95 = 1.6448536269514722


def prognoser(cls=AdaptivePrognoser, **prognosis):
    cfg = testing.fault_config(ParisLaw)
    sc = testing.scenario_for(cfg, cls, **{f"prognosis.{k}": v for k, v in prognosis.items()})
    return ParisLaw(cfg), cls(ParisLaw(cfg), sc)


def synthetic(p1_true: float, ticks: int, seed: int = 4):
    """Loads changing every 5 ticks over easy and medium terrain, the truth grown with
    ``p1_true`` from N(0, 0.01) with process noise 0.01, measurements with noise 0.01; the drives
    are the scenario's (p1 = P1), as the engine hands them to a prognoser."""
    rng = np.random.default_rng(seed)
    loads = np.repeat([paper_load(rng.choice([0.1, 0.1, 0.35]), rng.choice([0.2, 0.25]))
                       for _ in range(ticks // 5)], 5)
    truth = ParisLaw(testing.fault_config(ParisLaw, p1=p1_true))
    f = max(0.0, 0.1 * rng.standard_normal())
    zs = [f + 0.1 * rng.standard_normal()]
    for load in loads:
        f = float(truth.truth_step(np.array(f), p1_true * load ** 3, rng))
        zs.append(f + 0.1 * rng.standard_normal())
    return P1 * loads ** 3, np.array(zs), f


def filtered(prog, drives, zs):
    prog.update(zs[0])  # the mission's first measurement comes before the first tick
    for k, z in zip(drives, zs[1:]):
        prog.predict_tick(k)
        prog.update(z)
    return prog


# ---- the equations -----------------------------------------------------------------------------

@pytest.mark.parametrize("mean,var", [(20.0, 0.1), (0.3, 0.04), (0.0, 0.01), (-0.2, 0.01)])
@pytest.mark.parametrize("scale", [0.5, 1.0, 3.0])
def test_the_jacobian_is_the_derivative_of_the_transition(mean, var, scale):
    """dF/df by central differences in the fault's mean (its spread fixed: the rectified EKF
    linearises the drift of N(mean, var)), dF/dtheta by central differences in theta."""
    model = ParisLaw(testing.fault_config(ParisLaw))
    drive = P1 * paper_load(0.55, 0.25) ** 3

    def mean_after(m, theta):
        return float(transition(model.linearize, m, var, drive, scale * math.exp(theta))[0])

    _, d_f, d_theta = transition(model.linearize, mean, var, drive, scale)
    h = 1e-6
    fd_f = (mean_after(mean + h, 0.0) - mean_after(mean - h, 0.0)) / (2 * h)
    fd_theta = (mean_after(mean, h) - mean_after(mean, -h)) / (2 * h)
    assert float(d_f) == pytest.approx(fd_f, rel=1e-6, abs=1e-9)
    assert float(d_theta) == pytest.approx(fd_theta, rel=1e-6, abs=1e-12)
    assert float(d_theta) > 0  # a larger p1 grows the crack faster


def test_one_step_propagates_the_joint_covariance_like_monte_carlo():
    """(f, theta) jointly Gaussian, well clear of the floor, through one exact Paris step with a
    heavy drive: the predicted variance and covariance are the sample's."""
    model = ParisLaw(testing.fault_config(ParisLaw))
    drive = P1 * paper_load(0.75, 0.4) ** 3
    mean, var, cov, theta_var = 30.0, 0.5, 0.004, 0.0025
    m, v, c, tv = augmented_step(model.linearize, mean, var, cov, theta_var, drive, 1.0, 0.01,
                                 1e-4, 0.0)
    rng = np.random.default_rng(0)
    n = 400_000
    joint = rng.multivariate_normal([mean, 0.0], [[var, cov], [cov, theta_var]], n)
    f, theta = joint[:, 0], joint[:, 1]
    f1 = f + drive * np.exp(theta) * np.sqrt(f) + 0.1 * rng.standard_normal(n)
    assert float(m) == pytest.approx(f1.mean(), rel=2e-3)
    assert float(v) == pytest.approx(f1.var(), rel=0.02)
    assert float(c) == pytest.approx(np.cov(f1, theta)[0, 1], rel=0.02)
    assert tv == pytest.approx(theta_var + 1e-4)


def test_holding_at_the_floor_scales_the_covariance_by_the_share_above():
    """Stein's lemma: Cov(max(0, Y), theta) = P(Y > 0) Cov(Y, theta) for jointly Gaussian
    (Y, theta); here checked on a sample, with half the mass below the floor."""
    rng = np.random.default_rng(1)
    y, theta = rng.multivariate_normal([0.05, 0.0], [[0.01, 0.003], [0.003, 0.04]], 1_000_000).T
    held = np.maximum(y, 0.0)
    share = float(share_above(0.05, 0.01, 0.0))
    assert share == pytest.approx((y > 0).mean(), abs=2e-3)
    assert share * 0.003 == pytest.approx(np.cov(held, theta)[0, 1], rel=0.02)
    assert float(share_above(1.0, 0.0, 0.0)) == 1.0 and float(share_above(-1.0, 0.0, 0.0)) == 0.0
    assert float(share_above(-5.0, 1.0, -math.inf)) == 1.0


@pytest.mark.parametrize("theta_sd", [0.02, 0.05])
def test_the_prediction_is_the_monte_carlo_of_fault_and_parameter(theta_sd):
    """From f ~ N(20, 0.1) and log p1 ~ N(log P1, theta_sd^2), along the reference profile and
    its first 20 and 40 ticks: the mean within 1 %, the sd within 5 %, FVaR95 within 1.5 %."""
    model = ParisLaw(testing.fault_config(ParisLaw, critical=1e12))
    drives = testing._drives(model, REFERENCE_LOADS)
    lengths = np.array([20, 40, len(drives)])
    batch = np.zeros((3, len(drives)))
    for i, n in enumerate(lengths):
        batch[i, :n] = drives[:n]
    pred = adaptive_predict(model, 20.0, 0.1, 0.0, theta_sd ** 2, 1.0, 0.0, batch, lengths, Z95)
    rng = np.random.default_rng(2)
    n = 200_000
    theta = theta_sd * rng.standard_normal(n)
    f = 20.0 + math.sqrt(0.1) * rng.standard_normal(n)
    ends = {}
    for t, k in enumerate(drives, 1):
        f = np.maximum(f + k * np.exp(theta) * np.sqrt(np.maximum(f, 0.0))
                       + 0.1 * rng.standard_normal(n), 0.0)
        ends[t] = f.copy()
    for i, t in enumerate(lengths):
        assert pred.mean[i] == pytest.approx(ends[t].mean(), rel=0.01)
        assert math.sqrt(pred.var[i]) == pytest.approx(ends[t].std(), rel=0.05)
        assert pred.fvar[i] == pytest.approx(np.quantile(ends[t], 0.95), rel=0.015)
    assert (pred.rul_ticks == -1).all()


# ---- the filter ----------------------------------------------------------------------------------

def test_with_p1_known_it_is_the_plain_ekf():
    """p1_log_sd = 0, no random walk: the estimate and every prediction are the EKF's (filterpy's
    Joseph-form update and the compiled prediction kernel, to rounding)."""
    drives, zs, _ = synthetic(2 * P1, 120)
    model, adaptive = prognoser(p1_log_sd=0.0, p1_walk_var=0.0)
    _, ekf = prognoser(EKFPrognoser)
    adaptive.update(zs[0])
    ekf.update(zs[0])
    batch = np.vstack([drives[:60], drives[60:120]])
    for k, z in zip(drives, zs[1:]):
        for prog in (adaptive, ekf):
            prog.predict_tick(k)
            prog.update(z)
        assert adaptive.mean == pytest.approx(ekf.mean, rel=1e-9, abs=1e-12)
        assert adaptive.var == pytest.approx(ekf.var, rel=1e-9, abs=1e-15)
    a = adaptive.predict(batch, np.array([60, 33]))
    e = ekf.predict(batch, np.array([60, 33]))
    for field in ("mean", "var", "fvar"):
        np.testing.assert_allclose(getattr(a, field), getattr(e, field), rtol=1e-9)
    np.testing.assert_array_equal(a.rul_ticks, e.rul_ticks)
    assert adaptive.theta_var == 0.0 and adaptive.p1 == pytest.approx(P1, rel=1e-12)


def test_with_its_default_prior_it_follows_the_truth():
    """The contract's tracking and floor checks hold with the default prior too (with p1 known
    the whole contract holds: tests/test_hook_register_prognosers.py; with p1 uncertain the
    predictions are wider than the known model's Monte Carlo, by design)."""
    from missionsim.testing.prognosers import _check_floor_tracking, _check_tracking

    def build(mean0, var0, critical=1e12, process_var=None):
        cfg = testing.fault_config(ParisLaw, initial_mean=mean0, initial_var=var0,
                                   critical=critical)
        model = ParisLaw(cfg)
        return model, AdaptivePrognoser(model, testing.scenario_for(cfg, AdaptivePrognoser))

    _check_tracking(build, (20.0, 0.1), 0)
    _check_floor_tracking(build, (0.0, 0.01), 0)


def grid_posterior(drives, zs, thetas, prior_sd, particles=2000, seed=0, r=0.01):
    """p(log p1 | z) on the grid ``thetas`` (prior N(log P1, prior_sd^2)): each point's likelihood
    from a bootstrap particle filter of the fault given that p1, the same random numbers for all
    points."""
    rng = np.random.default_rng(seed)
    f = np.maximum(0.1 * rng.standard_normal(particles), 0.0)
    f = np.repeat(f[None, :], thetas.size, axis=0)
    scale = np.exp(thetas - math.log(P1))[:, None]
    loglik = np.zeros(thetas.size)
    for t, z in enumerate(zs):
        if t:
            noise = 0.1 * rng.standard_normal(particles)
            f = np.maximum(f + drives[t - 1] * scale * np.sqrt(np.maximum(f, 0.0)) + noise, 0.0)
        logw = -0.5 * (z - f) ** 2 / r
        top = logw.max(axis=1, keepdims=True)
        w = np.exp(logw - top)
        loglik += top[:, 0] + np.log(w.mean(axis=1))
        cum = np.cumsum(w / w.sum(axis=1, keepdims=True), axis=1)
        cum[:, -1] = 1.0
        positions = (rng.random() + np.arange(particles)) / particles
        f = np.take_along_axis(f, np.array([np.searchsorted(c, positions) for c in cum]), axis=1)
    logpost = loglik - 0.5 * ((thetas - math.log(P1)) / prior_sd) ** 2
    p = np.exp(logpost - logpost.max())
    return p / p.sum()


@pytest.mark.parametrize("ticks", [20, 80, 300])
def test_it_learns_a_p1_three_times_the_priors_as_the_grid_posterior_does(ticks):
    """Truth p1 = 3 x the prior's (1.1 prior sd away): the filter's posterior of log p1 has the
    grid posterior's mean (within half its sd) and sd (within 20 %), and its p1 approaches the
    truth's as the measurements accumulate."""
    drives, zs, f_end = synthetic(3 * P1, ticks)
    _, prog = prognoser(p1_log_sd=1.0, p1_walk_var=0.0)  # a static p1, as the oracle's
    filtered(prog, drives, zs)
    grid = np.linspace(math.log(P1) - 4.0, math.log(P1) + 4.0, 81)  # +-4 prior sd
    for _ in range(6):  # zoom in until the grid resolves the posterior
        p = grid_posterior(drives, zs, grid, 1.0)
        step = grid[1] - grid[0]
        mean = float(grid @ p)
        sd = math.sqrt(float(p @ (grid - mean) ** 2))
        if sd > 5 * step and p[0] < 1e-6 and p[-1] < 1e-6:
            break
        half = max(6 * sd, 2 * step)
        grid = np.linspace(mean - half, mean + half, 61)
    assert sd > 5 * step and p[0] < 1e-6 and p[-1] < 1e-6  # the grid holds the posterior
    assert abs(prog.theta - mean) < 0.5 * sd
    assert math.sqrt(prog.theta_var) == pytest.approx(sd, rel=0.2)
    assert prog.p1 == pytest.approx(3 * P1, rel=4 * sd)
    assert prog.mean == pytest.approx(f_end, abs=0.5)
    if ticks == 300:
        assert prog.p1 == pytest.approx(3 * P1, rel=0.01)


def test_with_the_truth_at_the_prior_it_stays_close_to_the_plain_ekf():
    drives, zs, _ = synthetic(P1, 300)
    _, adaptive = prognoser()  # the default prior and random walk
    _, ekf = prognoser(EKFPrognoser)
    filtered(adaptive, drives, zs)
    filtered(ekf, drives, zs)
    assert adaptive.p1 == pytest.approx(P1, rel=0.05)
    assert adaptive.mean == pytest.approx(ekf.mean, abs=0.05)
    assert adaptive.var == pytest.approx(ekf.var, rel=0.1)
    plans = np.vstack([drives[:100], drives[100:200]])
    a = adaptive.predict(plans, np.array([100, 100]))
    e = ekf.predict(plans, np.array([100, 100]))
    np.testing.assert_allclose(a.mean, e.mean, rtol=0.05)
    assert (a.fvar >= e.fvar - 1e-9).all()  # never narrower: p1 is still a little uncertain
    np.testing.assert_allclose(a.fvar, e.fvar, rtol=0.06)


# ---- in the engine -------------------------------------------------------------------------------

def test_it_is_chosen_by_name_and_refuses_other_fault_models(missionsim_small_scenario):
    sc = missionsim_small_scenario(**{"prognosis.method": "adaptive",
                                      "prognosis.p1_log_sd": 0.5,
                                      "truth.fault.p1": 1.5e-4})
    assert dict(sc.prognosis.params) == {"p1_log_sd": 0.5, "p1_walk_var": 1e-5}
    a = missionsim.run_mission(sc)
    b = missionsim.run_mission(sc)
    assert a.summary["outcome"] == "goal_reached"
    assert a.plans.equals(b.plans)
    with pytest.raises(ConfigError, match='prognosis.method: "adaptive" learns the Paris law'):
        missionsim_small_scenario(**{"prognosis.method": "adaptive",
                                     "fault.model": "exponential"})
    with pytest.raises(ConfigError, match="prognosis.p1_log_sd"):
        missionsim_small_scenario(**{"prognosis.method": "adaptive", "prognosis.p1_log_sd": -1})


def test_under_a_faster_truth_it_predicts_the_end_fault_the_ekf_misses(missionsim_small_scenario):
    """Truth p1 = 3 x the planner's: at the middle replan the EKF's FVaR95 is below the true end
    fault, the adaptive one's above it (the same plan: prognosis has no weight here)."""
    sc = missionsim_small_scenario(**{"truth.fault.p1": 1.5e-4, "fault.critical": 1e6})
    ekf = missionsim.run_mission(sc)
    adaptive = missionsim.run_mission(sc.replace(**{"prognosis.method": "adaptive"}))
    true_end = ekf.summary["fault_eom_true"]
    assert adaptive.summary["fault_eom_true"] == true_end
    mid = len(ekf.plans) // 2
    assert ekf.plans.plan_fvar.iloc[mid] < true_end < adaptive.plans.plan_fvar.iloc[mid]
