"""Calibration of the FVaR95 at the first replan: the true fault at the end of the mission lies at
or below it in 95 % of missions.  The full figure over 400+ paper-size missions is
``bench/calibration.py``; these are the modest versions.

The truth is simulated independently of the prognoser: f0 = max(0, N(0, 0.01)) (held at the floor,
as every tick of the truth model is), one measurement z0 = f0 + N(0, 0.01) before the first replan (as in a mission), then the truth model along the load
profile.  The prognoser sees only z0 and the profile.
"""

from __future__ import annotations

import math

import numpy as np

import missionsim
from missionsim import testing
from missionsim.health.ekf import EKFPrognoser
from missionsim.health.paris import ParisLaw
from missionsim.health.particle import ParticlePrognoser


def coverage(prognoser, n_trials: int, speed: float, ticks: int, seed: int = 11) -> float:
    cfg = testing.fault_config(ParisLaw)  # the paper's parameters
    model = ParisLaw(cfg)
    rng = np.random.default_rng(seed)
    terrain = rng.choice(testing.PAPER_TERRAINS, size=(n_trials, ticks))
    drives = model.drive(50 * (speed * terrain ** 0.2 + terrain * speed ** 0.5), 1.0)
    truth = np.maximum(rng.normal(0.0, 0.1, n_trials), 0.0)
    z0 = truth + rng.normal(0.0, 0.1, n_trials)
    for t in range(ticks):
        truth = model.truth_step(truth, drives[:, t], rng)
    sc = testing.scenario_for(cfg, prognoser)
    hits = 0
    for i in range(n_trials):
        prog = prognoser(model, sc)
        if callable(getattr(prog, "seed", None)):
            prog.seed(np.random.default_rng([seed, i]))
        prog.update(float(z0[i]))
        hits += truth[i] <= prog.predict(drives[i:i + 1], np.array([ticks])).fvar[0]
    return hits / n_trials


def test_particle_fvar95_is_calibrated_from_the_first_replan():
    """2000 trials (s.e. 0.005): the time-optimal profile at 0.4, the paper's 53 ticks."""
    frac = coverage(ParticlePrognoser, 2000, 0.4, 53)
    print(f"particle coverage {frac:.4f}")
    assert 0.93 <= frac <= 0.97


def test_ekf_fvar95_slightly_over_covers_from_near_zero():
    """The EKF's Gaussian cannot take the shape of the fault that starts at f ~ 0: the take-off
    time is random, so the end-of-mission fault is wide and left-skewed, and mu + 1.645 sigma of
    a Gaussian fitted through the guarded linearisation sits a little above its 95 % quantile.
    With the truth and the estimate held at the floor 0 the take-off is quicker and less random:
    the coverage measured 0.964 (0.984 with the unbounded truth, `fault.bounded = false`, where a
    negative fault never grew).  Recorded here so that a change to it is seen; docs/design.md."""
    frac = coverage(EKFPrognoser, 2000, 0.4, 53)
    print(f"ekf coverage {frac:.4f}")
    assert 0.95 <= frac <= 0.98


def test_calibrated_in_fully_observed_missions(missionsim_use, missionsim_small_scenario):
    """Missions: fully observed 10 x 8 maps, time-optimal (so the plan does not depend on the
    fault), 500 particles; truth at the end vs the first-replan prognosis of the executed path."""
    missionsim_use(testing.FirstReplanObserver())
    n = 150
    hits = []
    for i in range(n):
        sc = missionsim_small_scenario(**{"map.seed": 100 + i, "vehicle.sensor_range": 10,
                                          "prognosis.method": "particle",
                                          "prognosis.particles": 500, "fault.critical": 1e9})
        s = missionsim.run_mission(sc, seed=i).summary
        assert s["outcome"] == "goal_reached"
        assert s["first_executed_ticks"] == s["travel_steps"]
        hits.append(s["fault_eom_true"] <= s["first_fvar_executed"])
    frac = float(np.mean(hits))
    se = math.sqrt(0.95 * 0.05 / n)
    assert abs(frac - 0.95) <= 3 * se, frac
