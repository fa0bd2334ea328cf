"""EKF prognosis and estimation of the Paris-law fault (docs/reference.md §2.5, 2.4 step 4).

Every expectation comes from an oracle written here: a brute-force Monte Carlo of the truth model
f <- max(0, f + K max(f, 0)^p2 + N(0, q)) in plain numpy (without the outer max for the unbounded
model, ``fault.bounded = false``), exact closed forms where they exist (a random walk under zero
drive when unbounded, the deterministic recursion when there is no noise, one censoring step by
numerical integration), and the statistics of a filter tracking a simulated truth.  Nothing
re-derives the engine's own linearisation.

``ekf_predict`` dispatches to the Paris model's compiled kernel; ``ekf_predict_reference`` is the
generic numpy loop over ``ParisLaw.linearize`` (the step the online filter uses).  Both are held to
the same oracles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import missionsim
from missionsim.config import FaultConfig
from missionsim.health.ekf import EKFPrognoser, ekf_predict, ekf_predict_reference
from missionsim.health.paris import ParisLaw

Z95 = 1.6448536269514722  # standard normal 0.95-quantile
P1, P2, P3 = 5e-5, 0.5, 3.0
Q = 0.01  # paper process variance


def load(te: float, v: float) -> float:
    """Paper eq. 14."""
    return 50.0 * (v * te ** 0.2 + te * v ** 0.5)


def damage(te: float, v: float, dt: float = 1.0) -> float:
    """Drive K of one tick at one load: p1 L^p3 dt."""
    return P1 * load(te, v) ** P3 * dt


K_LOW = damage(0.1, 0.2)     # ~0.031
K_MID = damage(0.55, 0.2)    # ~0.47
K_SEMI = damage(0.35, 0.25)  # ~0.34
K_HIGH = damage(0.75, 0.4)   # ~3.9
K_MAX = damage(1.0, 0.4)     # ~6.9

PROFILES = {
    "const-low-100": [K_LOW] * 100,
    "const-mid-50": [K_MID] * 50,
    "const-max-20": [K_MAX] * 20,
    "piecewise-60": [K_LOW] * 20 + [K_HIGH] * 10 + [K_SEMI] * 30,
    "alternating-40": [K_MID, K_LOW, K_SEMI, 0.0] * 10,
}


def paris(**kw) -> ParisLaw:
    cfg = dict(p1=P1, p2=P2, p3=P3, process_var=Q, critical=1e12)
    cfg.update(kw)
    return ParisLaw(FaultConfig(**cfg))


def mc_quantities(mean0, var0, drives, q=Q, p2=P2, n=100_000, seed=0, floor=0.0):
    """Brute-force truth model held at ``floor`` (-inf: unbounded) from f0 ~ N(mean0, var0), the
    Gaussian a prediction starts from; per tick t = 1..T the sample mean, sd and 0.95-quantile."""
    rng = np.random.default_rng(seed)
    f = mean0 + math.sqrt(var0) * rng.standard_normal(n)
    sq = math.sqrt(q)
    means, sds, q95 = [], [], []
    for k in drives:
        f = np.maximum(f + k * np.maximum(f, 0.0) ** p2 + sq * rng.standard_normal(n), floor)
        means.append(f.mean())
        sds.append(f.std())
        q95.append(np.quantile(f, 0.95))
    return np.array(means), np.array(sds), np.array(q95)


PREDICTORS = {"compiled": ekf_predict, "reference": ekf_predict_reference}


@pytest.fixture(params=sorted(PREDICTORS))
def predict(request):
    return PREDICTORS[request.param]


def trajectory(model, mean0, var0, drives, z=Z95, predict=ekf_predict):
    """EKF prediction after every tick t = 1..T, from one batch call (plan t stops at tick t)."""
    drives = np.asarray(drives, dtype=float)
    T = drives.size
    return predict(model, mean0, var0, np.tile(drives, (T, 1)), np.arange(1, T + 1), z)


# ---- prediction vs Monte Carlo, well above zero ------------------------------------------------

@pytest.mark.parametrize("mean0,var0", [(5.0, 0.05), (20.0, 0.1), (50.0, 0.08)])
@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_prediction_matches_monte_carlo_above_zero(mean0, var0, profile):
    drives = PROFILES[profile]
    mc_mean, mc_sd, mc_q = mc_quantities(mean0, var0, drives, seed=sorted(PROFILES).index(profile))
    for name, predict in PREDICTORS.items():
        pred = trajectory(paris(), mean0, var0, drives, predict=predict)
        sd = np.sqrt(pred.var)
        assert np.all(np.isfinite(pred.mean)) and np.all(pred.var > 0), name
        np.testing.assert_allclose(pred.fvar, pred.mean + Z95 * sd, rtol=1e-12, err_msg=name)
        # every tick of the trajectory, not only the end
        np.testing.assert_allclose(pred.mean, mc_mean, rtol=0.02, err_msg=name)
        np.testing.assert_allclose(sd, mc_sd, rtol=0.10, err_msg=name)
        np.testing.assert_allclose(pred.fvar, mc_q, rtol=0.02, err_msg=name)
        # and in units of the spread: a one-tick lag of a steep trajectory would hide inside 2 %
        assert np.max(np.abs(pred.mean - mc_mean) / mc_sd) < 0.2, name
        assert np.max(np.abs(pred.fvar - mc_q) / mc_sd) < 0.2, name


def test_end_of_plan_batch_matches_monte_carlo(predict):
    """Several plans in one call: each row is that plan's own end-of-plan prognosis."""
    names = sorted(PROFILES)
    T = max(len(PROFILES[k]) for k in names)
    drives = np.zeros((len(names), T))
    n_ticks = np.array([len(PROFILES[k]) for k in names])
    for i, k in enumerate(names):
        drives[i, :n_ticks[i]] = PROFILES[k]
    pred = predict(paris(), 10.0, 0.07, drives, n_ticks, Z95)
    assert pred.mean.shape == pred.var.shape == pred.fvar.shape == pred.rul_ticks.shape == (len(names),)
    for i, k in enumerate(names):
        mc_mean, mc_sd, mc_q = mc_quantities(10.0, 0.07, PROFILES[k], n=100_000, seed=i)
        assert pred.mean[i] == pytest.approx(mc_mean[-1], rel=0.02)
        assert math.sqrt(pred.var[i]) == pytest.approx(mc_sd[-1], rel=0.10)
        assert pred.fvar[i] == pytest.approx(mc_q[-1], rel=0.02)


def test_zero_drive_is_an_exact_random_walk_when_unbounded(predict):
    """No load, no floor: f is a random walk, mean constant and variance var0 + t q, exactly."""
    for mean0, var0 in [(0.0, 0.01), (3.0, 0.05), (-0.2, 0.0)]:
        pred = trajectory(paris(bounded=False), mean0, var0, np.zeros(25), predict=predict)
        np.testing.assert_allclose(pred.mean, mean0, atol=1e-12)
        np.testing.assert_allclose(pred.var, var0 + Q * np.arange(1, 26), rtol=1e-12)


def _censored_by_quadrature(mean, var, floor=0.0):
    """Mean and variance of max(floor, Y), Y ~ N(mean, var), by numerical integration."""
    from scipy import integrate, stats

    y = stats.norm(mean, math.sqrt(var))
    lo = y.cdf(floor)
    m1 = floor * lo + integrate.quad(lambda x: x * y.pdf(x), floor, np.inf)[0]
    m2 = floor ** 2 * lo + integrate.quad(lambda x: x * x * y.pdf(x), floor, np.inf)[0]
    return m1, m2 - m1 * m1


@pytest.mark.parametrize("mean0,var0", [(0.0, 0.01), (0.1, 0.02), (-0.2, 0.05), (0.3, 0.0)])
def test_one_tick_without_drive_is_the_censored_gaussian(mean0, var0, predict):
    """One tick of zero drive from N(mean0, var0): the truth is max(0, f + w), and the prediction
    is exactly the moments of max(0, N(mean0, var0 + q)) (the first tick's input is the Gaussian
    itself, so the closure is exact there)."""
    pred = predict(paris(), mean0, var0, np.zeros((1, 1)), np.array([1]), Z95)
    m, v = _censored_by_quadrature(mean0, var0 + Q)
    assert pred.mean[0] == pytest.approx(m, rel=1e-7)
    assert pred.var[0] == pytest.approx(v, rel=1e-6)


def test_zero_drive_at_the_floor_is_a_censored_random_walk(predict):
    """No load, held at 0: the truth is the walk f <- max(0, f + w).  The estimate is never below
    the floor, its mean rises like the walk's, and its FVaR is within 25% of the walk's 0.95
    quantile (a Gaussian through the moments under-states the half-normal's tail: docs/design.md)."""
    pred = trajectory(paris(), 0.0, 0.01, np.zeros(25), predict=predict)
    mc_mean, mc_sd, mc_q = mc_quantities(0.0, 0.01, np.zeros(25), n=200_000, seed=5)
    assert np.all(pred.mean >= 0.0) and np.all(np.diff(pred.mean) > 0)
    np.testing.assert_allclose(pred.mean, mc_mean, rtol=0.10)
    np.testing.assert_allclose(pred.fvar, mc_q, rtol=0.25)


@pytest.mark.parametrize("mean0", [0.5, 5.0, 40.0])
def test_noise_free_prediction_is_the_deterministic_recursion_positive(mean0, predict):
    """With var0 = q = 0 the fault is deterministic; above zero the EKF is then exact."""
    drives = PROFILES["piecewise-60"]
    f, expect = mean0, []
    for k in drives:
        f = f + k * max(f, 0.0) ** P2
        expect.append(f)
    pred = trajectory(paris(process_var=0.0), mean0, 0.0, drives, predict=predict)
    np.testing.assert_allclose(pred.mean, expect, rtol=1e-9)
    np.testing.assert_allclose(pred.var, 0.0, atol=1e-12)


@pytest.mark.parametrize("bounded", [True, False])
@pytest.mark.parametrize("mean0", [0.0, -0.5])
def test_noise_free_prediction_is_the_deterministic_recursion_at_or_below_zero(mean0, bounded,
                                                                              predict):
    """f <= 0 with no noise never grows: f + K max(f, 0)^p2 = f.  Held at the floor, a negative
    start is lifted to 0 at the first tick; unbounded it stays at mean0.

    (Regression: an F_FLOOR=1e-9 floor on E[max(f, 0)] once made this grow to ~1e4 in 100 ticks.)
    """
    drives = [K_MID * 4] * 100  # terrain 0.55 at speed 0.4 (K ~ 2.2) for 100 ticks
    pred = trajectory(paris(process_var=0.0, bounded=bounded), mean0, 0.0, drives,
                      predict=predict)
    np.testing.assert_allclose(pred.mean, max(mean0, 0.0) if bounded else mean0, atol=1e-9)
    np.testing.assert_allclose(pred.var, 0.0, atol=1e-12)


# ---- near f = 0: the guarded linearisation -----------------------------------------------------

@pytest.mark.parametrize("k,T", [(K_LOW, 100), (K_SEMI, 10), (K_MID, 5), (K_MID, 50),
                                 (K_HIGH, 3), (K_MAX, 20)],
                         ids=["low-100", "semi-10", "mid-5", "mid-50", "high-3", "max-20"])
@pytest.mark.parametrize("var0", [0.01, 0.0])
@pytest.mark.parametrize("bounded", [True, False], ids=["floor", "unbounded"])
def test_fvar_near_zero_matches_monte_carlo(k, T, var0, bounded):
    """From f0 ~ N(0, var0): held at the floor, the FVaR is within 20% of the Monte Carlo on
    every tick (the censored walk's half-normal tail in the first ticks, docs/design.md) and
    within 5% at the end, once growth has taken over; unbounded within 10% on every tick."""
    drives = [k] * T
    _, mc_sd, mc_q = mc_quantities(0.0, var0, drives, n=200_000, seed=T,
                                   floor=0.0 if bounded else -np.inf)
    for name, predict in PREDICTORS.items():
        pred = trajectory(paris(bounded=bounded), 0.0, var0, drives, predict=predict)
        assert np.all(np.isfinite(pred.mean)) and np.all(np.isfinite(pred.var)), name
        assert np.all(np.isfinite(pred.fvar)), name
        # the predicted variance does not explode (the plain-EKF failure near f = 0)
        assert np.all(np.sqrt(pred.var) < 2.0 * mc_sd), name
        if bounded:
            assert np.all(pred.mean >= 0.0), name
            np.testing.assert_allclose(pred.fvar, mc_q, rtol=0.20, err_msg=name)
            assert pred.fvar[-1] == pytest.approx(mc_q[-1], rel=0.05), name
        else:
            np.testing.assert_allclose(pred.fvar, mc_q, rtol=0.10, err_msg=name)


@pytest.mark.parametrize("k", [K_LOW, K_MID, K_MAX], ids=["low", "mid", "max"])
def test_predicted_mean_grows_from_zero(k, predict):
    """A plain EKF at f0 = 0 has growth K * 0^p2 = 0 forever; the guarded one grows, monotonically."""
    pred = trajectory(paris(), 0.0, 0.01, [k] * 30, predict=predict)
    assert pred.mean[0] > 0.0
    assert np.all(np.diff(pred.mean) > 0.0)
    mc_mean, _, _ = mc_quantities(0.0, 0.01, [k] * 30, n=50_000, seed=3)
    assert pred.mean[-1] > 0.5 * mc_mean[-1]  # real growth, not a numerical crawl


def test_more_load_predicts_more_fault(predict):
    drives = np.array([[K_LOW] * 30, [K_MID] * 30, [K_MAX] * 30])
    pred = predict(paris(), 0.0, 0.01, drives, np.array([30, 30, 30]), Z95)
    assert np.all(np.diff(pred.mean) > 0) and np.all(np.diff(pred.fvar) > 0)


def test_z_alpha_sets_the_quantile(predict):
    drives = np.array([PROFILES["piecewise-60"]])
    for z in (0.0, 1.0, Z95, 2.326):
        pred = predict(paris(), 5.0, 0.05, drives, np.array([60]), z)
        assert pred.fvar[0] == pytest.approx(pred.mean[0] + z * math.sqrt(pred.var[0]), rel=1e-12)


# ---- RUL ---------------------------------------------------------------------------------------

RUL_CASES = [  # (mean0, var0, profile): above zero and from zero
    (5.0, 0.05, "const-mid-50"),
    (20.0, 0.1, "piecewise-60"),
    (50.0, 0.08, "alternating-40"),
    (0.0, 0.01, "const-mid-50"),
    (0.0, 0.01, "const-low-100"),
]


@pytest.mark.parametrize("mean0,var0,profile", RUL_CASES)
def test_rul_brackets_the_monte_carlo_crossing(mean0, var0, profile, predict):
    """With the critical fault set between the MC 0.95-quantiles of two ticks, RUL lies between."""
    drives = PROFILES[profile]
    T = len(drives)
    _, _, mc_q = mc_quantities(mean0, var0, drives, n=100_000, seed=11)
    tol = 0.02 if mean0 > 1.0 else 0.10  # the accuracy of FVaR checked above
    checked = 0
    for frac in (0.3, 0.6, 0.9):
        t_a = int(frac * T)  # critical set just above the MC quantile after tick t_a
        critical = mc_q[t_a - 1] * (1 + tol) + 1e-9
        if not np.all(np.diff(mc_q) > 0) or critical >= mc_q[-1] * (1 - tol):
            continue
        # first tick where the quantile is certainly above: q95 >= critical / (1 - tol)
        t_b = int(np.argmax(mc_q * (1 - tol) >= critical)) + 1
        pred = predict(paris(critical=critical), mean0, var0, np.array([drives]),
                       np.array([T]), Z95)
        assert t_a < pred.rul_ticks[0] <= t_b, (critical, t_a, t_b, pred.rul_ticks)
        checked += 1
    assert checked >= 2


@pytest.mark.parametrize("mean0,var0,profile", RUL_CASES[:3])
def test_rul_is_exact_tick_when_well_separated(mean0, var0, profile, predict):
    """Above zero the FVaR matches MC to far better than a tick's growth: RUL is that tick."""
    drives = PROFILES[profile]
    _, mc_sd, mc_q = mc_quantities(mean0, var0, drives, n=100_000, seed=12)
    steps = np.diff(mc_q)
    checked = 0
    for t in range(5, len(drives) - 1, 7):
        if steps[t] < 2.0 * mc_sd[t]:  # need a clear gap between ticks t+1 and t+2
            continue
        critical = 0.5 * (mc_q[t] + mc_q[t + 1])  # between the quantiles after ticks t+1, t+2
        pred = predict(paris(critical=critical), mean0, var0, np.array([drives]),
                       np.array([len(drives)]), Z95)
        assert pred.rul_ticks[0] == t + 2
        checked += 1
    assert checked >= 3


def test_rul_censored_when_fvar_stays_below_critical(predict):
    drives = np.array([PROFILES["const-mid-50"], PROFILES["piecewise-60"][:50]])
    _, _, q_a = mc_quantities(5.0, 0.05, drives[0], n=50_000, seed=1)
    _, _, q_b = mc_quantities(5.0, 0.05, drives[1], n=50_000, seed=2)
    critical = 1.2 * max(q_a[-1], q_b[-1])
    pred = predict(paris(critical=critical), 5.0, 0.05, drives, np.array([50, 50]), Z95)
    assert np.all(pred.fvar < critical)
    assert list(pred.rul_ticks) == [-1, -1]
    assert np.all(pred.censored)
    # one plan reaches it, the other does not: per-plan results
    critical = 0.5 * (q_a[-1] + q_b[-1])
    lo, hi = sorted([q_a[-1], q_b[-1]])
    pred = predict(paris(critical=critical), 5.0, 0.05, drives, np.array([50, 50]), Z95)
    reached = pred.fvar >= critical
    assert reached.sum() == 1
    assert np.all(pred.rul_ticks[~reached] == -1) and np.all(pred.rul_ticks[reached] >= 1)
    assert list(pred.censored) == list(~reached)
    assert lo < critical < hi


# ---- padding -----------------------------------------------------------------------------------

def test_n_ticks_stops_the_recursion(predict):
    rng = np.random.default_rng(42)
    n, T = 6, 80
    drives = rng.choice([K_LOW, K_SEMI, K_MID, K_HIGH, 0.0], size=(n, T))
    n_ticks = np.array([0, 1, 17, 40, 79, 80])
    for mean0, var0, critical in [(0.0, 0.01, 1e12), (5.0, 0.05, 150.0), (30.0, 0.1, 2000.0)]:
        model = paris(critical=critical)
        padded = drives.copy()
        for i, m in enumerate(n_ticks):
            padded[i, m:] = 50.0  # huge junk after each plan's end must not count
        batch = predict(model, mean0, var0, padded, n_ticks, Z95)
        for i, m in enumerate(n_ticks):
            if m == 0:
                assert batch.mean[i] == mean0 and batch.var[i] == var0
                assert batch.rul_ticks[i] == -1
                continue
            alone = predict(model, mean0, var0, drives[i:i + 1, :m], np.array([m]), Z95)
            assert batch.mean[i] == pytest.approx(alone.mean[0], rel=1e-12)
            assert batch.var[i] == pytest.approx(alone.var[0], rel=1e-12)
            assert batch.fvar[i] == pytest.approx(alone.fvar[0], rel=1e-12)
            assert batch.rul_ticks[i] == alone.rul_ticks[0]
        # the junk would have mattered: padding columns are really ignored, not just harmless
        full = predict(model, mean0, var0, padded, np.full(n, T), Z95)
        assert np.all(full.mean[n_ticks < T] > batch.mean[n_ticks < T])
    # with a critical reached only inside the padding, the short plan is censored
    model = paris(critical=200.0)
    drives = np.array([[K_LOW] * 10 + [K_MAX] * 30])
    short = predict(model, 5.0, 0.05, drives, np.array([10]), Z95)
    long = predict(model, 5.0, 0.05, drives, np.array([40]), Z95)
    assert short.rul_ticks[0] == -1 and long.rul_ticks[0] > 10


def test_compiled_kernel_equals_reference_loop():
    rng = np.random.default_rng(2024)
    n, T = 40, 120
    drives = rng.choice([0.0, K_LOW, K_SEMI, K_MID, K_HIGH, K_MAX], size=(n, T))
    n_ticks = rng.integers(0, T + 1, size=n)
    for mean0, var0, critical in [(0.0, 0.01, 300.0), (-0.3, 0.0, 50.0), (0.0, 0.0, 1e12),
                                  (2.0, 1e-6, 400.0), (25.0, 0.1, 2000.0), (-1.0, 0.02, 100.0)]:
        model = paris(critical=critical)
        a = ekf_predict(model, mean0, var0, drives, n_ticks, Z95)
        b = ekf_predict_reference(model, mean0, var0, drives, n_ticks, Z95)
        np.testing.assert_allclose(a.mean, b.mean, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(a.var, b.var, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(a.fvar, b.fvar, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(a.rul_ticks, b.rul_ticks)


# ---- the filter --------------------------------------------------------------------------------

def _scenario(measurement_var=0.04, process_var=Q, initial_mean=0.0, initial_var=0.01, risk=0.95):
    return missionsim.load_scenario({
        "fault": {"process_var": process_var, "initial_mean": initial_mean,
                  "initial_var": initial_var},
        "health": {"measurement_var": measurement_var},
        "prognosis": {"risk": risk},
    })


def _track(seed, n_ticks=1500, measurement_var=0.04, process_var=Q):
    """Own truth (with growth, piecewise loads, stops) and measurements; run the filter on it."""
    sc = _scenario(measurement_var=measurement_var, process_var=process_var)
    model = ParisLaw(sc.fault)
    ekf = EKFPrognoser(model, sc)
    rng = np.random.default_rng(seed)
    pattern = [K_LOW] * 40 + [0.0] * 10 + [K_SEMI * 0.2] * 30 + [K_MID * 0.1] * 20
    drives = np.resize(pattern, n_ticks)
    f = max(sc.fault.initial_mean + math.sqrt(sc.fault.initial_var) * rng.standard_normal(), 0.0)
    rows = []  # truth, prior mean, prior var, z, posterior mean, posterior var
    z = f + math.sqrt(measurement_var) * rng.standard_normal()
    ekf.update(z)
    rows.append((f, sc.fault.initial_mean, sc.fault.initial_var, z, ekf.mean, ekf.var))
    for k in drives:
        f = max(f + k * max(f, 0.0) ** P2 + math.sqrt(process_var) * rng.standard_normal(), 0.0)
        ekf.predict_tick(k)
        pm, pv = ekf.mean, ekf.var
        z = f + math.sqrt(measurement_var) * rng.standard_normal()
        ekf.update(z)
        rows.append((f, pm, pv, z, ekf.mean, ekf.var))
    return np.array(rows)


def test_filter_is_consistent_on_a_long_growing_truth():
    rows = np.vstack([_track(seed)[200:] for seed in (1, 2)])  # burn-in of 200 ticks
    truth, pm, pv, z, m, v = rows.T
    R = 0.04
    assert truth[-1] > 50.0  # it really grew
    nees = (truth - m) ** 2 / v
    nis = (z - pm) ** 2 / (pv + R)
    assert 0.8 < nees.mean() < 1.25, nees.mean()
    assert 0.8 < nis.mean() < 1.25, nis.mean()
    # innovations are unbiased and (nearly) white
    nu = (z - pm) / np.sqrt(pv + R)
    assert abs(nu.mean()) < 5 / math.sqrt(nu.size)
    lag1 = np.corrcoef(nu[:-1], nu[1:])[0, 1]
    assert abs(lag1) < 0.1
    # the estimate follows the truth: errors within 4 sd almost always, and beats the raw sensor
    assert np.mean(np.abs(truth - m) < 4 * np.sqrt(v)) > 0.995
    assert np.sqrt(np.mean((truth - m) ** 2)) < 0.8 * np.sqrt(np.mean((truth - z) ** 2))


@pytest.mark.parametrize("k", [K_MID, K_HIGH], ids=["mid", "high"])
def test_filter_is_consistent_through_the_take_off_from_zero(k):
    """Ensemble of short tracks from f0 ~ N(0, 0.01) under a heavy load: where the guarded
    Jacobian matters most (f small, K large), NEES and NIS still average about 1 per tick.

    Held at the floor, half the starts sit at exactly 0 and the first two priors under the heavy
    load are over-confident (NIS about 3: the linearised growth K sqrt(f) of a fault that near
    zero under-states its spread); from the third tick on, and for the posterior, about 1."""
    sc = _scenario(measurement_var=0.04)
    R, S, T = 0.04, 300, 30
    nees, nis = np.zeros(T), np.zeros(T)
    for seed in range(S):
        ekf = EKFPrognoser(ParisLaw(sc.fault), sc)
        rng = np.random.default_rng(10_000 + seed)
        f = max(0.1 * rng.standard_normal(), 0.0)
        ekf.update(f + 0.2 * rng.standard_normal())
        for t in range(T):
            f = max(f + k * max(f, 0.0) ** P2 + 0.1 * rng.standard_normal(), 0.0)
            ekf.predict_tick(k)
            pm, pv = ekf.mean, ekf.var
            z = f + 0.2 * rng.standard_normal()
            ekf.update(z)
            nees[t] += (f - ekf.mean) ** 2 / ekf.var / S
            nis[t] += (z - pm) ** 2 / (pv + R) / S
    assert 0.8 < nees.mean() < 1.25 and nees.max() < 2.5, nees
    assert 0.8 < nis.mean() < 1.25 and nis[2:].max() < 2.5 and nis.max() < 4.0, nis


def test_filter_variance_is_the_kalman_recursion():
    """Posterior variance and gain obey the scalar Kalman update with H = 1 wherever the estimate
    is clear of the floor (nearer, it is held at it: see the next test)."""
    rows = _track(7, n_ticks=300)
    truth, pm, pv, z, m, v = rows.T
    R = 0.04
    kalman_m, kalman_v = pm + pv / (pv + R) * (z - pm), pv * R / (pv + R)
    clear = kalman_m > 9.0 * np.sqrt(kalman_v)
    assert clear.sum() > 200
    np.testing.assert_allclose(v[clear], kalman_v[clear], rtol=1e-9)
    np.testing.assert_allclose(m[clear], kalman_m[clear], rtol=1e-9, atol=1e-12)
    held = ~clear
    held[0] = False  # row 0's prior is the raw initial Gaussian, held only afterwards
    mh, vh = zip(*(_censored_by_quadrature(a, b) for a, b in zip(kalman_m[held], kalman_v[held])))
    np.testing.assert_allclose(m[held], mh, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(v[held], vh, rtol=1e-5, atol=1e-12)
    assert np.all(m >= 0.0) and np.all(pm >= 0.0)
    # and the steady state sits near the random-walk Riccati fixed point for these small drives
    p = Q / 2 * (1 + math.sqrt(1 + 4 * R / Q))  # prior P- of f[k+1] = f[k] + w
    assert v[-50:].mean() == pytest.approx(p * R / (p + R), rel=0.1)


def test_filter_initial_state_and_prognoser_properties():
    sc = _scenario(initial_mean=2.5, initial_var=0.3, risk=0.9)
    ekf = EKFPrognoser(ParisLaw(sc.fault), sc)
    m0, v0 = _censored_by_quadrature(2.5, 0.3)  # 4.6 sd above the floor: held, but barely
    assert ekf.mean == pytest.approx(m0, rel=1e-9) and ekf.var == pytest.approx(v0, rel=1e-7)
    assert ekf.mean == pytest.approx(2.5, rel=1e-5) and ekf.var == pytest.approx(0.3, rel=1e-4)
    ekf.predict_tick(0.0)
    assert ekf.mean == pytest.approx(2.5, rel=1e-4) and ekf.var == pytest.approx(0.3 + Q, rel=1e-3)
    m1, v1 = ekf.mean, ekf.var
    pred = ekf.predict(np.array([[K_MID] * 10]), np.array([10]))
    direct = ekf_predict(ParisLaw(sc.fault), m1, v1, np.array([[K_MID] * 10]),
                         np.array([10]), 1.2815515655446004)
    assert pred.mean[0] == pytest.approx(direct.mean[0]) and pred.fvar[0] == pytest.approx(direct.fvar[0])
    # predicting does not move the estimate
    assert ekf.mean == m1 and ekf.var == v1


def test_filter_noise_free_fault_at_zero_stays_at_zero():
    """Regression: the F_FLOOR guard once made this estimate run away to hundreds (P = 0 ignores
    every measurement) while the truth stayed exactly 0."""
    sc = _scenario(process_var=0.0, initial_var=0.0, measurement_var=0.01)
    ekf = EKFPrognoser(ParisLaw(sc.fault), sc)
    rng = np.random.default_rng(0)
    for _ in range(80):
        ekf.predict_tick(K_MID)
        ekf.update(0.1 * rng.standard_normal())  # truth 0 plus sensor noise
    assert abs(ekf.mean) < 0.5


@pytest.mark.parametrize("p2,start", [(0.5, 0.0), (0.5, 30.0), (0.3, 5.0)])
def test_the_scalar_ekf_tick_gives_filterpy_s_numbers(p2, start):
    """The estimator's tick in floats against filterpy's ExtendedKalmanFilter (the reference,
    prognosis.implementation = "filterpy") on random drives and measurements, near the floor
    and clear of it: the same numbers to 1e-12."""
    sc = missionsim.load_scenario({"name": "e", "fault": {"p2": p2, "initial_mean": start}})
    ref = missionsim.load_scenario({"name": "e", "fault": {"p2": p2, "initial_mean": start},
                                    "prognosis": {"implementation": "filterpy"}})
    model = ParisLaw(sc.fault)
    fast, slow = EKFPrognoser(model, sc), EKFPrognoser(model, ref)
    assert fast.filter is None and slow.filter is not None
    rng = np.random.default_rng(int(start) + 7)
    for _ in range(300):
        drive = float(rng.uniform(0.0, 2.0))
        fast.predict_tick(drive)
        slow.predict_tick(drive)
        z = fast.mean + float(rng.normal(0.0, 0.3))
        fast.update(z)
        slow.update(z)
        assert fast.mean == pytest.approx(slow.mean, rel=1e-12, abs=1e-12)
        assert fast.var == pytest.approx(slow.var, rel=1e-12, abs=1e-15)
