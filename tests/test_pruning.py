"""The pruned replan (missionsim.planning.pruning; docs/design.md, "Pruning the plans that
cannot win").

- The growth constant bounds Phi(z) h(z)^(p2 - 1) on a dense grid computed independently (h by
  numerical integration at sample points), and the Mills-ratio bound of its tail holds.
- The EKF bound is above the compiled EKF's alpha-quantile at every tick of random, constant,
  alternating and spiky drive sequences within its drive bounds; without its variance growth
  term it is not (the test has teeth).
- The variance of the prediction is *not* monotone in an earlier tick's drive (p2 = 0.3): why the
  proof bounds the recursion instead of relying on monotonicity.
- Pruned and full replans give the same Decision, field by field, and the same prediction of
  every pair, on random maps (small and 128 x 128, several weight triples, a critical fault that
  never binds, one that binds at some replans and one that binds at all); whole missions are
  identical to the bit.
- The pruned replan applies only where its proof holds.
- The bound is non-decreasing in each argument (random points), which a kept cover relies on; a
  cover proves later replans only at or below its point, and missions with covers are the
  missions without pruning, to the bit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ndtr

import missionsim
from missionsim.health import paris_kernels
from missionsim.health.filter_kernels import ekf_predict
from missionsim.health.paris import ParisLaw
from missionsim.kernel.mission import build_components
from missionsim.planning import pruning
from missionsim.planning.pruning import ekf_bound, growth_constant
from missionsim.planning.step import Planner
from missionsim.world.grid import grid_for
from missionsim.world.sensing import Belief

Z95 = 1.6448536269514722


def _h(z: float) -> float:
    """E[max(X, 0)], X ~ N(z, 1), by quadrature (an oracle independent of the closed form)."""
    value, _ = integrate.quad(lambda x: x * math.exp(-0.5 * (x - z) ** 2) / math.sqrt(2 * math.pi),
                              0.0, np.inf, epsabs=0.0, epsrel=1e-12, limit=200)
    return value


@pytest.mark.parametrize("p2", [0.01, 0.2, 0.5, 0.8, 1.0])
def test_growth_constant_bounds_the_jacobian_term(p2):
    c = growth_constant(p2)
    z = np.arange(-30.0, 60.0, 1e-3)  # dense, closed form (no cancellation for z > -30)
    with np.errstate(divide="ignore"):
        h = z * ndtr(z) + np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
        g = ndtr(z) * h ** (p2 - 1.0)
    g = g[np.isfinite(g)]
    assert g.max() <= c
    assert c <= 1.02 * g.max()  # and not vacuous
    for zk in np.linspace(-8.0, 12.0, 41):  # quadrature at sample points
        assert ndtr(zk) * _h(zk) ** (p2 - 1.0) <= c
    assert 9.0 ** (p2 - 1.0) <= c  # the compiled tick's branch for z > 9


def test_mills_ratio_bound_of_the_tail():
    from scipy.special import erfcx

    u = np.linspace(0.05, 40.0, 4000)
    mills = math.sqrt(math.pi / 2) * erfcx(u / math.sqrt(2))  # Phi(-u) / phi(u)
    assert np.all(mills <= (u * u + 2) / (u ** 3 + 3 * u))
    assert np.all(1 - u * mills >= 1 / (u * u + 3))  # so h(-u) >= phi(u) / (u^2 + 3)


def _sequences(rng, k_first, k_rest, n_rows, horizon):
    """Drive sequences within the bound's drives: random, constant, alternating, spiky,
    zeros then the largest, the largest then zeros."""
    d = rng.uniform(0.0, k_rest, size=(n_rows, horizon))
    d[0] = k_rest
    d[1, ::2], d[1, 1::2] = k_rest, 0.0
    d[2] = np.where(rng.random(horizon) < 0.05, k_rest, 0.0)
    d[3, : horizon // 2], d[3, horizon // 2:] = 0.0, k_rest
    d[4, : horizon // 2], d[4, horizon // 2:] = k_rest, 0.0
    d[5:] *= rng.random((n_rows - 5, 1))  # plans of lower rates
    d[:, 0] = rng.uniform(0.0, k_first, size=n_rows)
    d[0, 0] = k_first
    return np.ascontiguousarray(d)


@pytest.mark.parametrize("p2", [0.2, 0.5, 0.9, 1.0])
@pytest.mark.parametrize("floor", [0.0, -math.inf])
def test_ekf_bound_is_above_the_compiled_prediction_at_every_tick(p2, floor):
    rng = np.random.default_rng(int(p2 * 10) + (floor == 0.0))
    params = np.array([p2])
    c = growth_constant(p2)
    cases = 0
    for m0, v0, k, q in [(0.0, 0.01, 4.0, 0.01), (1e-3, 1e-8, 0.5, 0.0), (50.0, 4.0, 0.01, 1.0),
                         (1e4, 1e-4, 20.0, 0.01), (-2.0, 0.5, 1.0, 0.01), (0.0, 0.0, 1e-3, 0.0),
                         (3.0, 100.0, 2.0, 0.1)]:
        if floor == 0.0 and m0 < 0.0:
            continue
        horizon = int(rng.integers(20, 300))
        k_first = k * rng.uniform(0.0, 2.0)
        drives = _sequences(rng, k_first, k, 64, horizon)
        n_ticks = rng.integers(1, horizon + 1, size=64).astype(np.int64)
        n_ticks[:6] = horizon
        bound = ekf_bound(m0, v0, k_first, k, horizon, q, floor, Z95, p2, c)
        if not bound < 1e140:  # (p2 near 1: the variance grows past float range)
            horizon = 20
            drives, n_ticks = drives[:, :horizon], np.minimum(n_ticks, horizon)
            drives = np.ascontiguousarray(drives)
            bound = ekf_bound(m0, v0, k_first, k, horizon, q, floor, Z95, p2, c)
        # the bound as the critical fault: no plan may reach it at any tick
        mean, var, rul = ekf_predict(paris_kernels.linearize_equation, params, m0, v0, drives,
                                     n_ticks, q, bound, Z95, floor)
        assert np.all(rul == -1), (m0, v0, k, q)
        assert np.all(mean + Z95 * np.sqrt(var) < bound)
        cases += 1
        assert bound < 1e140
    assert cases >= 6


def test_the_bound_without_its_variance_growth_fails():
    # the test above has teeth: dropping the Jacobian's growth of the sd (growth 0) is beaten
    params = np.array([0.5])
    drives = np.full((1, 200), 4.0)
    bound = ekf_bound(0.0, 0.01, 4.0, 4.0, 200, 0.01, 0.0, Z95, 0.5, 0.0)
    mean, var, rul = ekf_predict(paris_kernels.linearize_equation, params, 0.0, 0.01, drives,
                                 np.array([200]), 0.01, bound, Z95, 0.0)
    assert rul[0] > 0


def test_the_predicted_variance_is_not_monotone_in_an_earlier_drive():
    # p2 = 0.3: a larger first drive raises the mean, which lowers the later Jacobian more
    # than it raised the first: the variance falls (so the proof does not assume monotonicity)
    params = np.array([0.3])
    out = [ekf_predict(paris_kernels.linearize_equation, params, 100.0, 1e-4,
                       np.array([[k1, 1000.0]]), np.array([2]), 0.0, 1e12, Z95, 0.0)
           for k1 in (0.0, 10.0)]
    assert out[1][0][0] > out[0][0][0]  # the mean grows
    assert out[1][1][0] < out[0][1][0]  # the variance does not


# ---- pruned and full replans ----------------------------------------------------------------

def _scenario(size, seed, weights, critical, **extra):
    data = {"name": "prune", "seed": seed, "map": {"width": size, "height": size, "seed": seed},
            "vehicle": {"start": [0, 0], "goal": [size, size], "sensor_range": 4},
            "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
            "fault": {"critical": critical}}
    for key, value in extra.items():
        data.setdefault(key, {}).update(value)
    return missionsim.load_scenario(data)


def _same(a, b):
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), field.name
        else:
            assert x == y, field.name


def _walk(sc, steps, rng, random_critical=False):
    """Two planners on one belief and prognoser, pruned and full, along the pruned one's
    decisions, with random phases and drives (and a critical fault drawn log-uniform in
    [10, 1e6] at each step, across the bound, with ``random_critical``); every decision
    compared.  Returns the pruning."""
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    belief = Belief(grid, est)
    pruned = Planner(grid, sc, fm, prog, cost, field="incremental")
    full = Planner(grid, sc, fm, prog, cost, field="incremental")
    full.pruning = None
    assert pruned.pruning is not None
    s = (float(sc.vehicle.start[0]), float(sc.vehicle.start[1]))
    goal = (float(sc.vehicle.goal[0]), float(sc.vehicle.goal[1]))
    for k in range(steps):
        belief.sweep(s, sc.vehicle.sensor_range)
        if random_critical:
            fm.critical = float(10.0 ** rng.uniform(1.0, 6.0))
        phase = float(rng.uniform(0.0, sc.health.dt))
        partial = float(rng.uniform(0.0, 2.0)) * phase
        a = pruned.step(s, belief, phase, partial)
        b = full.step(s, belief, phase, partial)
        if a is None or b is None:
            assert a is None and b is None
            break
        _same(a, b)
        if k % 5 == 0:  # the prediction of every pair, as the full path made it
            pa, pb = pruned.last_prediction, full.last_prediction
            for name in ("mean", "var", "fvar", "rul_ticks", "censored_fraction"):
                np.testing.assert_array_equal(getattr(pa, name), getattr(pb, name))
        if a.execute_to == goal:
            break
        s = a.execute_to
        for _ in range(int(rng.integers(1, 12))):  # the health ticks of the leg
            prog.predict_tick(float(rng.uniform(0.0, 3.0)))
        prog.update(float(prog.mean) + float(rng.normal(0.0, 0.1)))
    return pruned.pruning


@pytest.mark.parametrize("weights", [(1.0, 0.0, 0.0), (0.5, 0.5, 0.0), (0.0, 1.0, 0.0)])
@pytest.mark.parametrize("critical,binds", [(1e12, "never"), (None, "sometimes"),
                                            (20.0, "always")])
def test_pruned_replans_decide_as_the_full_path(weights, critical, binds):
    rng = np.random.default_rng(7)
    proven = general = 0
    for seed in range(4):
        size = int(rng.integers(12, 40))
        sc = _scenario(size, seed, weights, 1e12 if critical is None else critical)
        p = _walk(sc, 60, rng, random_critical=critical is None)
        proven, general = proven + p.proven, general + p.general
    if binds == "never":
        assert proven > 0 and general == 0
    elif binds == "always":
        assert proven == 0 and general > 0
    else:
        assert proven > 0 and general > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_pruned_replans_decide_as_the_full_path_on_a_128_map(seed):
    rng = np.random.default_rng(seed)
    p = _walk(_scenario(128, seed, (1.0, 0.0, 0.0), 1e12), 25, rng)
    assert p.proven > 0


@pytest.mark.parametrize("critical", [1e12, 400.0])
def test_pruned_missions_are_the_full_missions(critical, monkeypatch):
    sc = _scenario(24, 3, (1.0, 0.0, 0.0), critical)
    a = missionsim.run_mission(sc)
    monkeypatch.setattr(pruning, "ENABLED", False)
    b = missionsim.run_mission(sc)
    for frame in ("plans", "steps"):
        assert getattr(a, frame).equals(getattr(b, frame)), frame
    sa, sb = dict(a.summary), dict(b.summary)
    sa.pop("wall_time_s"), sb.pop("wall_time_s")
    assert sa == sb


class _OwnLinearize(ParisLaw):
    def linearize(self, mean, var, drive):
        return super().linearize(mean, var, drive)


@pytest.mark.parametrize("change,applies", [
    ({}, True),
    ({"cost": {"w_time": 0.5, "w_prognosis": 0.5}}, False),
    ({"prognosis": {"method": "particle", "particles": 50}}, False),
    ({"planner": {"cost_to_go": "field_dstar"}}, False),
    ({"prognosis": {"unseen_terrain": "sampled", "terrain_samples": 4}}, False),
    ({"fault": {"model": "exponential"}}, False),
    ({"fault": {"p2": 0.001}}, False),
])
def test_the_pruned_replan_applies_only_where_its_proof_holds(change, applies):
    sc = _scenario(12, 0, (1.0, 0.0, 0.0), 1e12, **change)
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    planner = Planner(grid, sc, fm, prog, cost, rng=np.random.default_rng(0))
    assert (planner.pruning is not None) == applies
    assert Planner(grid, sc, fm, prog, cost, field="reference").pruning is None
    if applies:  # a fault model that replaces the law's equations is not the law of the proof
        own = _OwnLinearize(sc.fault)
        assert Planner(grid, sc, own, prog, cost).pruning is None


@pytest.mark.parametrize("p2", [0.2, 0.5, 1.0])
@pytest.mark.parametrize("floor", [0.0, -math.inf])
def test_ekf_bound_is_non_decreasing_in_each_argument(p2, floor):
    """What a kept cover relies on (Pruning._covered): raising the mean, variance, drives or
    ticks never lowers the bound (random points, each argument raised alone and all at once)."""
    rng = np.random.default_rng(int(10 * p2))
    c = growth_constant(p2)
    for _ in range(200):
        point = [float(rng.uniform(0.0 if floor == 0.0 else -5.0, 50.0)),
                 float(10.0 ** rng.uniform(-8, 2)), float(rng.uniform(0.0, 3.0)),
                 float(rng.uniform(0.0, 3.0)), int(rng.integers(1, 200))]
        args = (0.01, floor, Z95, p2, c)
        base = ekf_bound(*point, *args)
        up = [point[0] + abs(float(rng.normal(0, 5))), point[1] * float(rng.uniform(1, 3)),
              point[2] * float(rng.uniform(1, 2)), point[3] * float(rng.uniform(1, 2)),
              point[4] + int(rng.integers(0, 50))]
        for i in range(5):
            raised = list(point)
            raised[i] = up[i]
            assert ekf_bound(*raised, *args) >= base
        assert ekf_bound(*up, *args) >= base


def test_a_kept_cover_proves_later_replans_and_changes_nothing(monkeypatch):
    sc = _scenario(48, 2, (1.0, 0.0, 0.0), 1e12)
    grid = grid_for(sc)
    fm, prog, est, cost = build_components(sc)
    a = missionsim.run_mission(sc)
    monkeypatch.setattr(pruning, "COVER", 0.0)  # a cover at the point itself: rarely reused
    b = missionsim.run_mission(sc)
    with monkeypatch.context() as m:
        m.setattr(pruning, "ENABLED", False)
        c = missionsim.run_mission(sc)
    for frame in ("plans", "steps"):
        assert getattr(a, frame).equals(getattr(c, frame)), frame
        assert getattr(b, frame).equals(getattr(c, frame)), frame
    monkeypatch.undo()
    planner = Planner(grid, sc, fm, prog, cost, field="incremental")
    assert planner.pruning is not None
    belief = Belief(grid, est)
    s = (0.0, 0.0)
    for _ in range(30):  # along its own decisions (the mean up ~30 % a replan): half covered
        belief.sweep(s, sc.vehicle.sensor_range)
        d = planner.step(s, belief, 0.0, 0.0)
        s = d.execute_to
        prog.predict_tick(0.5)
    assert planner.pruning.proven == 30 and planner.pruning.covered >= 15


def test_a_cover_is_not_used_above_its_point():
    p = pruning.Pruning(0.5)
    constants = (0.01, 0.0, Z95, 0.5, p.growth, 1e6)
    p.cover = (10.0, 1.0, 2.0, 2.0, 100, constants)
    assert p._covered(10.0, 1.0, 2.0, 2.0, 100, constants)
    assert p._covered(5.0, 0.5, 0.0, 1.0, 3, constants)
    for above in [(10.1, 1.0, 2.0, 2.0, 100), (10.0, 1.1, 2.0, 2.0, 100),
                  (10.0, 1.0, 2.1, 2.0, 100), (10.0, 1.0, 2.0, 2.1, 100),
                  (10.0, 1.0, 2.0, 2.0, 101)]:
        assert not p._covered(*above, constants)
    assert not p._covered(5.0, 0.5, 0.0, 1.0, 3, constants[:5] + (1e5,))  # another critical
    assert not p._covered(math.nan, 0.5, 0.0, 1.0, 3, constants)
