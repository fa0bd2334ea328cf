"""Field D* cost-to-go per replan: repaired incrementally (LPA*) against recomputed from scratch.

    python bench/field_dstar_repair.py [--sizes 64,128] [--repeat 3]

Runs a corner-to-corner mission with ``[planner] cost_to_go = "field_dstar"`` on an N x N random
map (seed = repetition), sensor range 4, time weight 1, once with ``field="incremental"`` and
once with ``field="dijkstra"`` (the missions are identical), after a warm-up mission.  Prints
the medians over the repetitions of the mean field time per replan (the first replan, the
initial search, excluded) and of the mission wall time.
"""

from __future__ import annotations

import argparse
import statistics
import time

import missionsim


def scenario(size: int, seed: int) -> dict:
    return {"name": f"fds{size}", "seed": seed,
            "map": {"width": size, "height": size, "seed": seed},
            "vehicle": {"start": [0, 0], "goal": [size, size], "sensor_range": 4},
            "fault": {"critical": 1e12}, "planner": {"cost_to_go": "field_dstar"}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="64,128")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warm = missionsim.load_scenario(scenario(12, 0))
    for field in ("incremental", "dijkstra"):
        missionsim.run_mission(warm, field=field)
    for size in (int(s) for s in args.sizes.split(",")):
        rows: dict[str, list[tuple[float, float]]] = {"incremental": [], "dijkstra": []}
        for rep in range(args.repeat):
            sc = missionsim.load_scenario(scenario(size, rep))
            for field in rows:
                t0 = time.perf_counter()
                result = missionsim.run_mission(sc, field=field)
                wall = time.perf_counter() - t0
                rows[field].append((1e3 * float(result.replan_timing[1:, 1].mean()), wall))
        for field, vals in rows.items():
            print(f"{size}x{size}  {field:11s}  field {statistics.median(v[0] for v in vals):7.2f}"
                  f" ms/replan   mission {statistics.median(v[1] for v in vals):6.2f} s")


if __name__ == "__main__":
    main()
