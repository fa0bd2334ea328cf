"""Calibration of the prognosis: the PIT, covered and RUL columns of plans.parquet and the
per-mission summary entries, against independent oracles (scipy's normal CDF, a brute-force
Monte Carlo of the chosen plan from the prognoser's recorded state, hand-computed cases)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import missionsim
from missionsim.health import calibration
from missionsim.health.calibration import alpha_lambda, mission_calibration, pit, prognostic_horizon

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper" / "s4_weighted.toml"


def paper(**overrides):
    return missionsim.load_scenario(PAPER).replace(**overrides)


# ---- the PIT of one prediction ----------------------------------------------------------------

def test_the_gaussian_pit_is_the_normal_cdf_at_the_truth():
    rng = np.random.default_rng(4)
    for _ in range(50):
        mean, var, truth = rng.uniform(0, 300), rng.uniform(0.01, 400), rng.uniform(0, 300)
        assert pit(truth, mean, var) == pytest.approx(
            stats.norm.cdf(truth, loc=mean, scale=math.sqrt(var)), abs=1e-12)
    assert pit(5.0, 5.0, 0.0) == 1.0 and pit(4.999, 5.0, 0.0) == 0.0  # a point prediction
    assert math.isnan(pit(math.nan, 1.0, 1.0))


def test_the_sample_pit_is_the_empirical_cdf_and_ignores_the_moments():
    rng = np.random.default_rng(5)
    draws = rng.gamma(2.0, 3.0, 997)
    for truth in (0.0, 1.5, 6.0, 20.0, 1e3):
        want = sum(1 for d in draws if d <= truth) / len(draws)
        assert pit(truth, -1e9, 1e-9, draws) == want


# ---- the columns of a mission -------------------------------------------------------------------

def test_the_ekf_covers_exactly_where_its_pit_is_at_most_the_risk():
    # a guess below the paper's, so that the truth falls inside the predicted distributions
    sc = paper(**{"estimator.guess": 0.35})
    risk = sc.prognosis.risk
    pits = []
    for seed in (1, 2, 3):
        r = missionsim.run_mission(sc, seed=seed)
        assert r.summary["outcome"] == "goal_reached"
        plans, truth = r.plans, r.summary["fault_eom_true"]
        assert truth == r.steps.fault_true.iloc[-1]
        want = stats.norm.cdf(truth, loc=plans.plan_fault_mean,
                              scale=np.sqrt(plans.plan_fault_var))
        np.testing.assert_allclose(plans.pit, want, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(plans.covered, (truth <= plans.plan_fvar).astype(float))
        np.testing.assert_array_equal(plans.covered == 1.0, plans.pit <= risk)
        assert plans.rul_true.isna().all() and plans.rul_covered.isna().all()
        pits += plans.pit.tolist()
    # covered and not covered, and PITs inside (0, 1): the checks above can fail
    pits = np.array(pits)
    assert (pits <= risk).any() and (pits > risk).any()
    assert np.count_nonzero((pits > 0.01) & (pits < 0.99)) >= 3


def test_the_particle_pit_matches_a_brute_force_prediction_of_the_chosen_plan(monkeypatch):
    """Each replan's PIT against a Monte Carlo of the chosen plan from the prognoser's state at
    that replan (its equally weighted particles), with 40 independent noise paths per particle
    drawn by the fault model's own truth transition."""
    from missionsim.health.particle import ParticlePrognoser

    seen = []
    original = ParticlePrognoser.predict

    def predict(self, drives, n_ticks):
        pred = original(self, drives, n_ticks)
        seen.append((self.equal_weight_particles().copy(), np.array(drives), np.array(n_ticks),
                     pred))
        return pred

    monkeypatch.setattr(ParticlePrognoser, "predict", predict)
    sc = paper(**{"estimator.guess": 0.35, "prognosis.method": "particle",
                  "prognosis.particles": 400})
    model = missionsim.kernel.mission.build_fault_model(sc)
    rng = np.random.default_rng(99)
    checked = 0
    for seed in (2, 3):
        seen.clear()
        r = missionsim.run_mission(sc, seed=seed)
        assert r.summary["outcome"] == "goal_reached" and len(seen) == len(r.plans)
        checked += _compare_with_brute_force(r, seen, model, rng)
    assert checked >= 3  # some replans put the truth inside the distribution


def _compare_with_brute_force(r, seen, model, rng) -> int:
    """Check every replan of ``r``; the number whose oracle PIT is inside (0.02, 0.98)."""
    truth = r.summary["fault_eom_true"]
    checked = 0
    for (start, drives, n_ticks, pred), row in zip(seen, r.plans.itertuples()):
        win = np.flatnonzero((pred.fvar == row.plan_fvar) & (pred.mean == row.plan_fault_mean))
        assert win.size >= 1
        k = win[0]
        assert pred.samples.shape == (drives.shape[0], 400)
        f = np.repeat(start, 40)
        for t in range(n_ticks[k]):
            f = model.truth_step(f, drives[k, t], rng)
        oracle = float(np.mean(f <= truth))
        assert row.pit == np.mean(pred.samples[k] <= truth)
        # the prognoser's 400 draws against 16 000: within 4.5 binomial standard errors
        se = math.sqrt(max(oracle * (1 - oracle), 1e-4) / 400)
        assert abs(row.pit - oracle) <= 4.5 * se + 1e-9, (row.Index, row.pit, oracle)
        assert row.covered == float(truth <= row.plan_fvar)
        checked += 0.02 < oracle < 0.98
    return checked


def test_the_decision_carries_only_the_chosen_plans_draws():
    from missionsim.health.particle import particle_statistics
    from missionsim.planning.step import _row_of

    f_end = np.arange(12.0).reshape(3, 4)
    pred = particle_statistics(f_end, np.full((3, 4), -1), 0.95, 100.0)
    assert pred.samples is f_end
    row = _row_of(pred.samples, 1)
    np.testing.assert_array_equal(row, [4.0, 5.0, 6.0, 7.0])
    assert row.base is None  # its own memory, not a view of every plan's draws
    assert _row_of(None, 1) is None


def test_a_mission_that_does_not_reach_the_goal_has_no_pit():
    r = missionsim.run_mission(paper(**{"limits.max_steps": 30}), seed=1)
    assert r.summary["outcome"] == "step_limit"
    cols = ["pit", "covered", "rul_true", "rul_covered"]
    assert r.plans[cols].isna().all().all()
    assert all(math.isnan(r.summary[k]) for k in calibration.SUMMARY_KEYS)


def test_an_end_of_life_has_the_true_rul_and_no_coverage_below_critical():
    critical = 120.0
    r = missionsim.run_mission(paper(**{"fault.critical": critical}), seed=1)
    s, plans = r.summary, r.plans
    assert s["outcome"] == "end_of_life" and s["fault_eom_true"] >= critical
    assert plans.pit.isna().all()
    np.testing.assert_array_equal(plans.covered.isna(), plans.plan_fvar >= critical)
    assert (plans.covered.dropna() == 0.0).all()
    np.testing.assert_allclose(plans.rul_true, s["mission_time"] - plans.t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(plans.rul_covered, (plans.rul_true >= plans.plan_rul) * 1.0)
    assert s["rul_coverage"] == plans.rul_covered.mean()
    assert s["rul_alpha_lambda"] in (0.0, 1.0)
    assert s["rul_horizon"] == s["rul_horizon"] or math.isnan(s["rul_horizon"])


# ---- the summary entries ----------------------------------------------------------------------

def test_the_mission_entries_of_hand_made_rows():
    plans = pd.DataFrame({
        "t": [0.0, 10.0, 20.0, 30.0, 40.0],
        "plan_fvar": [30.0, 25.0, 22.0, 21.0, 20.5],
        "plan_rul": [60.0] * 5, "plan_rul_censored": [True] * 5,
        "pit": [0.10, 0.50, 0.97, 0.99, 0.60],
        "covered": [1.0, 1.0, 0.0, 0.0, 1.0],
        "rul_true": [math.nan] * 5, "rul_covered": [math.nan] * 5})
    out = mission_calibration(plans, truth=20.0, outcome="goal_reached")
    assert out["coverage"] == pytest.approx(3 / 5)
    assert (out["pit_first"], out["pit_mid"], out["pit_last"]) == (0.10, 0.97, 0.60)
    assert (out["covered_first"], out["covered_mid"], out["covered_last"]) == (1.0, 0.0, 1.0)
    assert out["sharpness_first"] == 1.5
    assert math.isnan(out["rul_alpha_lambda"]) and math.isnan(out["rul_horizon"])
    # unknown flags do not count in the coverage
    out = mission_calibration(plans.assign(covered=[0.0, np.nan, np.nan, 1.0, np.nan]), 20.0,
                              "goal_reached")
    assert out["coverage"] == 0.5 and math.isnan(out["covered_mid"])
    assert list(out) == list(calibration.SUMMARY_KEYS)


# ---- alpha-lambda and the prognostic horizon, by hand ------------------------------------------

T = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
RUL_TRUE = 50.0 - T  # the end of life at t = 50: [50, 40, 30, 20, 10]
RUL = np.array([30.0, 45.0, 20.0, 21.0, 9.0])
# alpha = 0.2 bounds on the RUL: [40, 60], [32, 48], [24, 36], [16, 24], [8, 12]
#                     in bounds:   no        yes        no        yes      yes
NONE = np.zeros(5, dtype=bool)


def test_alpha_lambda_by_hand():
    # lambda = 0.5: t_lambda = 25, the replan at t = 30 predicts 21 in [16, 24]
    assert alpha_lambda(T, RUL, NONE, RUL_TRUE, alpha=0.2, lam=0.5) == 1.0
    # lambda = 0.4: t_lambda = 20, the replan at t = 20 predicts 20 outside [24, 36]
    assert alpha_lambda(T, RUL, NONE, RUL_TRUE, alpha=0.2, lam=0.4) == 0.0
    # alpha = 0.4 widens it to [18, 42]
    assert alpha_lambda(T, RUL, NONE, RUL_TRUE, alpha=0.4, lam=0.4) == 1.0
    # a censored prediction (a lower bound only) is never within
    censored = NONE.copy()
    censored[3] = True
    assert alpha_lambda(T, RUL, censored, RUL_TRUE, alpha=0.2, lam=0.5) == 0.0
    # no replan at or after t_lambda = 0 + 0.9 * 50 = 45
    assert math.isnan(alpha_lambda(T, RUL, NONE, RUL_TRUE, alpha=0.2, lam=0.9))
    assert math.isnan(alpha_lambda(T, RUL, NONE, np.full(5, np.nan)))
    assert (calibration.RUL_ALPHA, calibration.RUL_LAMBDA) == (0.2, 0.5)  # the documented ones


def test_prognostic_horizon_by_hand():
    # the first prediction within its bounds is at t = 10: PH = 50 - 10
    assert prognostic_horizon(T, RUL, NONE, RUL_TRUE, alpha=0.2) == 40.0
    censored = NONE.copy()
    censored[1] = True
    assert prognostic_horizon(T, RUL, censored, RUL_TRUE, alpha=0.2) == 20.0  # then t = 30
    assert prognostic_horizon(T, RUL, NONE, RUL_TRUE, alpha=0.5) == 50.0  # 30 in [25, 75]
    assert math.isnan(prognostic_horizon(T, RUL * 3, NONE, RUL_TRUE, alpha=0.2))


def test_alpha_lambda_and_horizon_agree_with_progpy():
    """The same numbers as NASA ProgPy's metrics (skipped when progpy is not installed)."""
    metrics = pytest.importorskip("progpy.metrics")
    from progpy.predictors import ToEPredictionProfile
    from progpy.uncertain_data import ScalarData

    eol = 50.0
    profile = ToEPredictionProfile()
    for t, rul in zip(T, RUL):
        profile.add_prediction(float(t), ScalarData({"EOL": float(t + rul)}))
    for lam, alpha in ((0.5, 0.2), (0.4, 0.2), (0.4, 0.4)):
        theirs = metrics.alpha_lambda(profile, {"EOL": eol}, lam * eol, alpha, 0.5)["EOL"]
        assert alpha_lambda(T, RUL, NONE, RUL_TRUE, alpha=alpha, lam=lam) == float(theirs)

    def within(tte, truth):
        return {k: abs(tte.mean[k] - truth[k]) <= 0.2 * truth[k] for k in truth}

    ph = metrics.prognostic_horizon(profile, within, {"EOL": eol})["EOL"]
    assert prognostic_horizon(T, RUL, NONE, RUL_TRUE, alpha=0.2) == ph


def test_a_campaign_carries_the_calibration_of_every_run(tmp_path):
    from campaign_kit import TWO_CASES, write_campaign

    from missionsim.cli import main

    path = write_campaign(tmp_path, TWO_CASES, replications=4, maps=2)
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    runs = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert set(calibration.SUMMARY_KEYS) <= set(runs.columns)
    goal = runs[runs.outcome == "goal_reached"]
    assert len(goal) > 0
    assert goal.coverage.between(0, 1).all() and goal.pit_first.between(0, 1).all()
    for where in ("first", "mid", "last"):  # the EKF: covered exactly where PIT <= risk
        np.testing.assert_array_equal(goal[f"covered_{where}"] == 1.0,
                                      goal[f"pit_{where}"] <= 0.95)
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert "coverage_mean" in summary and "pit_first_mean" in summary


def test_a_mission_result_plots_its_calibration():
    import matplotlib.pyplot as plt

    r = missionsim.run_mission(paper(**{"estimator.guess": 0.35}), seed=1)
    fig = r.plot_calibration()
    assert fig.axes[0].get_ylabel() == "PIT / share covered [probability]"
    plt.close(fig)


def test_a_run_record_from_before_the_calibration_is_still_whole():
    from missionsim.campaign.records import summary_problem

    r = missionsim.run_mission(paper(), seed=1)
    summary = {k: v for k, v in r.summary.items() if k != "config"}
    assert summary_problem(summary) is None
    older = {k: v for k, v in summary.items() if k not in calibration.SUMMARY_KEYS}
    assert summary_problem(older) is None  # kept on resume; NaN in runs.parquet
    assert "'pit_first'" in summary_problem({**summary, "pit_first": "0.5"})
    assert "'replans'" in summary_problem({k: v for k, v in summary.items() if k != "replans"})
