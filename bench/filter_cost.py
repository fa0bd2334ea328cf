"""What filterpy's EKF costs a paper-size mission: the same mission with the estimator's tick
by filterpy's ``ExtendedKalmanFilter`` (``prognosis.implementation = "filterpy"``, the reference)
and by the scalar EKF in floats (``"compiled"``, the default).

    python bench/filter_cost.py [--repeat N]

Prints the median in-process mission time (scenarios/paper/s4_weighted.toml, seeds 100..) of
each, measured alternately in the same sitting, and checks that the two missions agree:
identical decisions, estimates equal to 1e-9.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import missionsim

ROOT = Path(__file__).resolve().parents[1]


def mission_ms(scenario, seed: int) -> float:
    t0 = time.perf_counter()
    missionsim.run_mission(scenario, seed=seed)
    return 1e3 * (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    compiled = missionsim.load_scenario(ROOT / "scenarios/paper/s4_weighted.toml")
    filterpy = compiled.replace(**{"prognosis.implementation": "filterpy"})
    for sc in (compiled, filterpy):  # warm-up
        for seed in (1, 2):
            missionsim.run_mission(sc, seed=seed)
    times: dict[str, list[float]] = {"compiled": [], "filterpy": []}
    for seed in range(args.repeat):  # alternately, so that the machine's drift hits both
        times["filterpy"].append(mission_ms(filterpy, 100 + seed))
        times["compiled"].append(mission_ms(compiled, 100 + seed))
    a = missionsim.run_mission(filterpy, seed=100)
    b = missionsim.run_mission(compiled, seed=100)
    decisions = ["target_x", "target_y", "exec_x", "exec_y", "speed"]
    same = a.plans[decisions].equals(b.plans[decisions])
    close = np.allclose(a.steps[["fault_mean", "fault_var"]], b.steps[["fault_mean", "fault_var"]],
                        rtol=1e-9, atol=1e-12)
    print(f"with filterpy's EKF     {statistics.median(times['filterpy']):.1f} ms")
    print(f"with the scalar EKF     {statistics.median(times['compiled']):.1f} ms")
    print(f"same decisions {same}, estimates equal to 1e-9 {close}")


if __name__ == "__main__":
    main()
