"""What filterpy's EKF costs a paper-size mission: the same mission with the estimator's tick
done by the same scalar equations in plain Python instead (an experiment for the decision
recorded in docs/performance.md; the engine itself keeps filterpy, the estimator the design
card names).

    python bench/filter_cost.py [--repeat N]

Prints the median in-process mission time (scenarios/paper/s4_weighted.toml, seeds 100..) with
filterpy's ``ExtendedKalmanFilter`` and with the scalar stand-in, and checks that the two
missions agree: identical decisions, estimates equal to 1e-9.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import missionsim
from missionsim.health import ekf

ROOT = Path(__file__).resolve().parents[1]


class ScalarEKF(ekf.EKFPrognoser):
    """filterpy's predict and (Joseph-form) update for a scalar state with H = 1."""

    def __init__(self, fault_model, scenario) -> None:
        super().__init__(fault_model, scenario)
        self._m = float(fault_model.initial_mean)
        self._v = float(fault_model.initial_var)

    @property
    def mean(self) -> float:
        return self._m

    @property
    def var(self) -> float:
        return self._v

    def predict_tick(self, drive: float) -> None:
        m, jac = self.model.linearize_tick(self._m, self._v, drive)
        self._m, self._v = m, jac * jac * self._v + self.model.process_var

    def update(self, measurement: float) -> None:
        p, r = self._v, self.measurement_var
        k = p / (p + r)
        self._m += k * (measurement - self._m)
        self._v = (1.0 - k) * p * (1.0 - k) + k * r * k


def median_ms(scenario, repeat: int) -> float:
    for seed in (1, 2):
        missionsim.run_mission(scenario, seed=seed)
    times = []
    for seed in range(repeat):
        t0 = time.perf_counter()
        missionsim.run_mission(scenario, seed=100 + seed)
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    scenario = missionsim.load_scenario(ROOT / "scenarios/paper/s4_weighted.toml")
    with_filterpy = median_ms(scenario, args.repeat)
    a = missionsim.run_mission(scenario, seed=100)
    original = ekf.EKFPrognoser
    from missionsim import plugins

    components = plugins.registry().components["prognoser"]
    components["ekf"] = ScalarEKF  # the stand-in, under the scenario's name
    try:
        scalar = median_ms(scenario, args.repeat)
        b = missionsim.run_mission(scenario, seed=100)
    finally:
        components["ekf"] = original
    decisions = ["target_x", "target_y", "exec_x", "exec_y", "speed"]
    same = a.plans[decisions].equals(b.plans[decisions])
    close = np.allclose(a.steps[["fault_mean", "fault_var"]], b.steps[["fault_mean", "fault_var"]],
                        rtol=1e-9, atol=1e-12)
    print(f"with filterpy's EKF     {with_filterpy:.1f} ms")
    print(f"with the scalar EKF     {scalar:.1f} ms")
    print(f"same decisions {same}, estimates equal to 1e-9 {close}")


if __name__ == "__main__":
    main()
