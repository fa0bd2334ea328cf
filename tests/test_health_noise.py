"""The noise of whole missions (docs/reference.md §2.5): truth and measurement residuals, seeds, the initial fault.

Oracles: the truth model's own definition applied to the recorded columns (a tick whose load
column equals one pure load L(te, v) applied one load for the whole tick, so its drive is
p1 L^p3 dt exactly), chi-square bounds on sample variances, and the scalar Kalman update inverted
to recover each tick's prior from the recorded posterior.

The truth and the estimate are held at the floor 0 (docs/reference.md §2.5).  Residual and Kalman checks use
the ticks that follow a state well clear of it (chosen on the past only, so no selection on the
noise under test), where the hold cannot act; the initial fault is checked against the censored
normal max(0, N(mean0, var0)).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import missionsim

P_BOUND = 1e-6  # two-sided probability of a false alarm of each statistical bound


def scenario(seed=1, **sections):
    data = {"seed": seed}
    for key, value in sections.items():
        data[key] = value
    return missionsim.load_scenario(data)


def var_bounds(n: int, var: float, dof: int | None = None) -> tuple[float, float]:
    """Chi-square interval of a sample variance of n values with known (dof = n) or fitted mean."""
    dof = n if dof is None else dof
    lo = stats.chi2.ppf(P_BOUND / 2, dof) / dof * var
    hi = stats.chi2.ppf(1 - P_BOUND / 2, dof) / dof * var
    return lo, hi


def mean_bound(n: int, var: float) -> float:
    return stats.norm.ppf(1 - P_BOUND / 2) * math.sqrt(var / n)


def pure_loads(sc) -> np.ndarray:
    """Every load one piece can apply: L(te, v) for the map's terrains and the speeds, and 0."""
    tes = [t for t in sc.map.terrain_values if t < sc.map.obstacle]
    loads = [50.0 * (v * te ** 0.2 + te * v ** 0.5) for te in tes for v in sc.vehicle.speeds]
    return np.array([0.0, *loads])


def truth_residuals(sc, steps: pd.DataFrame) -> np.ndarray:
    """w[k] = f[k] - (f[k-1] + K[k] max(f[k-1], 0)^p2) on ticks that applied a single load and
    whose noise-free next value is more than 8 noise sd above the floor 0 (there the hold acts
    with probability < 1e-15; the choice depends on the past only)."""
    fc, dt = sc.fault, sc.health.dt
    f = steps["fault_true"].to_numpy()
    load = steps["load"].to_numpy()[1:]  # the load averaged over tick (k-1, k]
    pure = np.any(np.isclose(load[:, None], pure_loads(sc)[None, :], rtol=1e-12, atol=1e-12),
                  axis=1)
    drive = fc.p1 * load ** fc.p3 * dt
    expect = f[:-1] + drive * np.maximum(f[:-1], 0.0) ** fc.p2
    w = f[1:] - expect
    clear = expect > 8.0 * math.sqrt(fc.process_var)
    return w[pure & clear]


NOISE_CASES = [
    {"process_var": 0.01, "measurement_var": 0.04},
    {"process_var": 0.0025, "measurement_var": 0.09},
]


@pytest.fixture(scope="module", params=NOISE_CASES, ids=lambda c: f"q{c['process_var']}-r{c['measurement_var']}")
def gaussian_runs(request):
    c = request.param
    sc = scenario(fault={"process_var": c["process_var"]},
                  health={"measurement": "gaussian", "measurement_var": c["measurement_var"]})
    runs = [missionsim.run_mission(sc, seed=s) for s in range(1, 21)]
    return c, sc, runs


def test_measurement_residuals_have_the_measurement_variance(gaussian_runs):
    c, sc, runs = gaussian_runs
    e = np.concatenate([r.steps["measurement"].to_numpy() - r.steps["fault_true"].to_numpy()
                        for r in runs])
    r_var = c["measurement_var"]
    assert e.size >= 1000
    assert abs(e.mean()) < mean_bound(e.size, r_var)
    lo, hi = var_bounds(e.size, r_var)
    assert lo < np.mean(e ** 2) < hi, (np.mean(e ** 2), r_var)
    # Gaussian, not merely of the right variance
    assert stats.kstest(e / math.sqrt(r_var), "norm").pvalue > P_BOUND
    # one measurement per tick, independent from tick to tick
    assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) < 5 / math.sqrt(e.size)


def test_truth_residuals_have_the_process_variance(gaussian_runs):
    c, sc, runs = gaussian_runs
    w = np.concatenate([truth_residuals(sc, r.steps) for r in runs])
    ticks = sum(len(r.steps) - 1 for r in runs)
    q = c["process_var"]
    assert w.size >= 1000 and w.size > 0.6 * ticks  # most ticks apply one load, clear of 0
    assert abs(w.mean()) < mean_bound(w.size, q)
    lo, hi = var_bounds(w.size, q)
    assert lo < np.mean(w ** 2) < hi, (np.mean(w ** 2), q)
    assert stats.kstest(w / math.sqrt(q), "norm").pvalue > P_BOUND
    # the truth really grew under load: the residuals are tiny next to the growth
    growth = np.concatenate([np.diff(r.steps["fault_true"].to_numpy()) for r in runs])
    assert np.mean(growth) > 20 * math.sqrt(q)


def test_truth_does_not_use_the_estimate_or_the_measurement(gaussian_runs):
    """The residuals of the truth are independent of the measurement noise of the same tick."""
    c, sc, runs = gaussian_runs
    w_all, e_all = [], []
    for r in runs:
        s = r.steps
        fc = sc.fault
        f = s["fault_true"].to_numpy()
        load = s["load"].to_numpy()[1:]
        w = f[1:] - (f[:-1] + fc.p1 * load ** fc.p3 * sc.health.dt * np.maximum(f[:-1], 0) ** fc.p2)
        e_prev = (s["measurement"] - s["fault_true"]).to_numpy()[:-1]
        pure = np.any(np.isclose(load[:, None], pure_loads(sc)[None, :], rtol=1e-12), axis=1)
        w_all.append(w[pure])
        e_all.append(e_prev[pure])
    w, e = np.concatenate(w_all), np.concatenate(e_all)
    assert abs(np.corrcoef(w, e)[0, 1]) < 5 / math.sqrt(w.size)


def test_noise_free_truth_is_the_deterministic_law():
    """process_var = 0: every single-load tick follows the law exactly; from f0 = 0 nothing grows
    (f = 0 is a fixed point), and neither does the estimate (regression: it once ran away)."""
    sc = scenario(seed=3, fault={"process_var": 0.0, "initial_mean": 1.0, "initial_var": 0.0})
    r = missionsim.run_mission(sc)
    w = truth_residuals(sc, r.steps)
    assert w.size > 0.7 * (len(r.steps) - 1)
    np.testing.assert_allclose(w, 0.0, atol=1e-9 * r.steps["fault_true"].abs().max())
    sc = scenario(seed=3, fault={"process_var": 0.0, "initial_mean": 0.0, "initial_var": 0.0})
    r = missionsim.run_mission(sc)
    assert np.all(r.steps["fault_true"] == 0.0)
    np.testing.assert_allclose(r.steps["fault_mean"], 0.0, atol=1e-9)
    np.testing.assert_allclose(r.steps["fault_var"], 0.0, atol=1e-12)


# ---- the paper's measurement ---------------------------------------------------------------------

def priors_from_posteriors(steps: pd.DataFrame, r_var: float):
    """Invert the scalar Kalman update (H = 1): P+ = P- R / (P- + R), m+ = m- + P+/R (z - m-)."""
    v = steps["fault_var"].to_numpy()
    m = steps["fault_mean"].to_numpy()
    z = steps["measurement"].to_numpy()
    gain = v / r_var
    pv = v * r_var / (r_var - v)
    pm = (m - gain * z) / (1.0 - gain)
    return pm, pv, z


def clear_rows(steps: pd.DataFrame, margin: float = 5.0) -> np.ndarray:
    """Ticks k >= 1 whose previous posterior mean is above ``margin``: the prior and posterior of
    tick k are then far from the floor, unheld, and the Kalman inversion is exact (chosen on the
    past only)."""
    m = steps["fault_mean"].to_numpy()
    rows = np.zeros(m.size, dtype=bool)
    rows[1:] = m[:-1] > margin
    return rows


@pytest.fixture(scope="module")
def paper_runs():
    sc = scenario(health={"measurement": "paper", "measurement_var": 0.01})
    return sc, [missionsim.run_mission(sc, seed=s) for s in range(1, 19)]


def test_paper_measurements_are_uniform_over_two_sigma_of_the_prior(paper_runs):
    sc, runs = paper_runs
    u = []
    for r in runs:
        assert r.summary["outcome"] in {"goal_reached", "end_of_life", "no_route", "step_limit"}
        pm, pv, z = priors_from_posteriors(r.steps, sc.health.measurement_var)
        rows = clear_rows(r.steps)
        assert np.all(pv[rows] > 0)
        u.append(((z - pm) / (2.0 * np.sqrt(pv)))[rows])
    u = np.concatenate(u)
    assert u.size >= 800
    assert np.all(np.abs(u) <= 1.0 + 1e-6)  # inside [mu - 2 sigma, mu + 2 sigma]
    assert stats.kstest(u, stats.uniform(loc=-1, scale=2).cdf).pvalue > P_BOUND
    assert abs(u.mean()) < mean_bound(u.size, 1 / 3)


def test_paper_measurements_carry_no_information_about_the_truth(paper_runs, gaussian_runs):
    """Gaussian measurements follow the truth's deviation from the prior; paper ones do not."""
    def corr(sc, runs):
        a, b = [], []
        for r in runs:
            pm, pv, z = priors_from_posteriors(r.steps, sc.health.measurement_var)
            rows = clear_rows(r.steps)
            a.append((z - pm)[rows])
            b.append((r.steps["fault_true"].to_numpy() - pm)[rows])
        a, b = np.concatenate(a), np.concatenate(b)
        return np.corrcoef(a, b)[0, 1], a.size

    sc_p, runs_p = paper_runs
    rho_p, n_p = corr(sc_p, runs_p)
    _, sc_g, runs_g = gaussian_runs
    rho_g, _ = corr(sc_g, runs_g)
    assert rho_g > 0.3
    assert abs(rho_p) < 5 / math.sqrt(n_p)
    # and so, unlike gaussian ones, they are not centred on the truth with variance R
    e = np.concatenate([(r.steps["measurement"] - r.steps["fault_true"]).to_numpy() for r in runs_p])
    lo, hi = var_bounds(e.size, sc_p.health.measurement_var)
    assert not (lo < np.mean(e ** 2) < hi)


def test_gaussian_filter_posterior_is_the_kalman_update(gaussian_runs):
    """The recorded estimate is a Kalman update of a prior with positive variance, every tick."""
    c, sc, runs = gaussian_runs
    for r in runs[:4]:
        pm, pv, z = priors_from_posteriors(r.steps, c["measurement_var"])
        rows = clear_rows(r.steps)
        assert rows.sum() > 0.5 * len(rows)
        assert np.all(pv[rows] > 0) and np.all(r.steps["fault_var"] < c["measurement_var"])
        # the prior of tick k is at least the posterior of tick k-1 plus the process noise
        post = r.steps["fault_var"].to_numpy()
        assert np.all(pv[rows] >= np.r_[np.nan, post[:-1]][rows] + c["process_var"] - 1e-12)
        # near the floor the estimate is held: never below it
        assert np.all(r.steps["fault_mean"] >= 0.0) and np.all(r.steps["fault_true"] >= 0.0)


# ---- seeds -------------------------------------------------------------------------------------

def _summary_without_wall(r):
    return {k: v for k, v in r.summary.items() if k != "wall_time_s"}


def test_same_seed_same_mission():
    sc = scenario(seed=5)
    a, b = missionsim.run_mission(sc), missionsim.run_mission(sc)
    assert _summary_without_wall(a) == _summary_without_wall(b)
    pd.testing.assert_frame_equal(a.steps, b.steps, check_exact=True)
    pd.testing.assert_frame_equal(a.plans, b.plans, check_exact=True)
    # the seed argument overrides the scenario's seed, and is reported
    c = missionsim.run_mission(scenario(seed=99), seed=5)
    assert c.summary["seed"] == 5
    pd.testing.assert_frame_equal(a.steps, c.steps, check_exact=True)
    pd.testing.assert_frame_equal(a.plans, c.plans, check_exact=True)
    assert {k: v for k, v in _summary_without_wall(c).items() if k != "config"} == \
        {k: v for k, v in _summary_without_wall(a).items() if k != "config"}


def test_same_seed_paper_mode_is_reproducible():
    sc = scenario(seed=8, health={"measurement": "paper"})
    a, b = missionsim.run_mission(sc), missionsim.run_mission(sc)
    assert _summary_without_wall(a) == _summary_without_wall(b)
    pd.testing.assert_frame_equal(a.steps, b.steps, check_exact=True)
    pd.testing.assert_frame_equal(a.plans, b.plans, check_exact=True)


def test_another_seed_changes_the_noise_not_the_map():
    sc = scenario(seed=5)
    a, b = missionsim.run_mission(sc, seed=5), missionsim.run_mission(sc, seed=6)
    assert a.steps["fault_true"].iloc[0] != b.steps["fault_true"].iloc[0]
    n = min(len(a.steps), len(b.steps))
    assert not np.allclose(a.steps["fault_true"].iloc[:n], b.steps["fault_true"].iloc[:n])
    ea = (a.steps["measurement"] - a.steps["fault_true"]).iloc[:n].to_numpy()
    eb = (b.steps["measurement"] - b.steps["fault_true"]).iloc[:n].to_numpy()
    assert not np.allclose(ea, eb)
    np.testing.assert_array_equal(a.grid.terrain, b.grid.terrain)  # the map has its own seed


# ---- the initial fault ---------------------------------------------------------------------------

SHORT = {"vehicle": {"start": [3, 2], "goal": [4, 2]}}  # adjacent nodes: a mission of ~3 ticks


@pytest.mark.parametrize("mean0,var0", [(2.0, 0.25), (0.0, 0.01)])
def test_initial_fault_distribution(mean0, var0):
    """The true initial fault is max(0, N(mean0, var0)): its mass at 0 is Phi(-mean0 / sd) and its
    positive part the normal truncated at 0."""
    sc = scenario(fault={"initial_mean": mean0, "initial_var": var0}, **SHORT)
    n = 400
    f0 = np.empty(n)
    for i in range(n):
        r = missionsim.run_mission(sc, seed=1000 + i)
        assert r.steps["t"].iloc[0] == 0.0
        f0[i] = r.steps["fault_true"].iloc[0]
    sd = math.sqrt(var0)
    assert np.all(f0 >= 0.0)
    p_zero = stats.norm.cdf(-mean0 / sd)
    zeros = int(np.sum(f0 == 0.0))
    assert stats.binomtest(zeros, n, p_zero).pvalue > P_BOUND, (zeros, n, p_zero)
    positive = f0[f0 > 0.0]
    truncated = stats.truncnorm((0.0 - mean0) / sd, np.inf, loc=mean0, scale=sd)
    assert stats.kstest(positive, truncated.cdf).pvalue > P_BOUND
    # the estimator starts from the configured prior held at the floor, then one Kalman update
    # with the t = 0 measurement (held again only if that posterior comes near the floor)
    from missionsim.health.base import censored_moments

    r = missionsim.run_mission(sc, seed=1)
    R = sc.health.measurement_var
    m_prior, v_prior = censored_moments(mean0, var0, 0.0)
    z = r.steps["measurement"].iloc[0]
    m_post = m_prior + v_prior / (v_prior + R) * (z - m_prior)
    m_held, v_held = censored_moments(m_post, v_prior * R / (v_prior + R), 0.0)
    assert r.steps["fault_mean"].iloc[0] == pytest.approx(float(m_held), rel=1e-9)
    assert r.steps["fault_var"].iloc[0] == pytest.approx(float(v_held), rel=1e-9)


def test_initial_fault_without_variance_is_the_initial_mean():
    sc = scenario(fault={"initial_mean": 1.5, "initial_var": 0.0}, **SHORT)
    for seed in (1, 2, 3):
        r = missionsim.run_mission(sc, seed=seed)
        assert r.steps["fault_true"].iloc[0] == 1.5
        assert r.steps["fault_mean"].iloc[0] == 1.5 and r.steps["fault_var"].iloc[0] == 0.0
