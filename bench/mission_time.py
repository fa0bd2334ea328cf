"""Median in-process wall time of one paper-size mission (20x16 map), after warm-up.

    python bench/mission_time.py [SCENARIO] [--repeat N] [--cost-to-go field_dstar]

Prints the median and quartiles over N missions (default 30) of the scenario (default
scenarios/paper/s4_weighted.toml), each with its own noise seed, after two warm-up missions
(numba compilation and imports are not counted), and the median CPU time of this thread per
mission (on a loaded machine it moves less than the wall time).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import missionsim

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios/paper/s4_weighted.toml"))
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--cost-to-go", default=None, choices=["corner", "field_dstar"],
                    help="override the scenario's planner.cost_to_go")
    args = ap.parse_args()
    scenario = missionsim.load_scenario(args.scenario)
    if args.cost_to_go is not None:
        scenario = scenario.replace(**{"planner.cost_to_go": args.cost_to_go})
    for seed in (1, 2):  # warm-up
        missionsim.run_mission(scenario, seed=seed)
    times = []
    cpu = []
    replans = []
    for seed in range(args.repeat):
        t0, c0 = time.perf_counter(), time.thread_time()
        result = missionsim.run_mission(scenario, seed=100 + seed)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        replans.append(result.summary["replans"])
    q1, med, q3 = statistics.quantiles(times, n=4)
    print(f"scenario        {scenario.name} (cost-to-go {scenario.planner.cost_to_go})")
    print(f"missions        {args.repeat} (seeds 100..{99 + args.repeat})")
    print(f"median          {1000 * statistics.median(times):.1f} ms")
    print(f"quartiles       {1000 * q1:.1f} .. {1000 * q3:.1f} ms")
    print(f"median CPU      {1000 * statistics.median(cpu):.1f} ms (this thread)")
    print(f"median replans  {statistics.median(replans):.0f}")
    print(f"per replan      {1000 * statistics.median(times) / statistics.median(replans):.2f} ms")


if __name__ == "__main__":
    main()
