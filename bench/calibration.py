"""Calibration of the FVaR95 that a prognoser predicts at the first replan.

    python bench/calibration.py [--missions N] [--prognosers particle,ekf] [--weights 1,0,0]
                                [--size 20x16] [--particles 1000] [--workers 2]

Runs N fully observed missions (sensor range >= the map size) with the paper's parameters
(scenarios/paper/s1_time.toml by default: Paris law p1 = 5e-5, p2 = 0.5, p3 = 3, f0 ~ N(0, 0.01),
process and measurement variance 0.01), each on its own random map (map.seed = i) with its own
noise seed (i), and reports for each prognoser the fraction of missions whose true fault at the
end is at or below

- ``first plan``: the FVaR95 the prognoser predicted at the first replan for the plan it chose
  (row 0 of plans.parquet, ``plan_fvar``), and
- ``executed``: the FVaR95 the same prognoser, in the state it had at the first replan, predicts
  along the load profile the vehicle then actually drove (taken by the observer plugin
  :class:`missionsim.testing.FirstReplanObserver` through the observer hooks).

The second isolates the prognoser from the receding horizon: after the first replan the vehicle
may take a shortcut (any-angle headings) or change speed, so the executed profile is not quite
the first plan's.  With the binomial standard error sqrt(0.95 x 0.05 / N) printed beside.
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import missionsim
from missionsim import plugins
from missionsim.testing import FirstReplanObserver

ROOT = Path(__file__).resolve().parents[1]


def _init_worker() -> None:
    pm = plugins.get_plugin_manager()
    pm.register(FirstReplanObserver(), name="first-replan-observer")
    plugins.use(pm)


def _one(job: tuple[dict, int]) -> dict:
    overrides, i = job
    sc = missionsim.load_scenario(ROOT / "scenarios/paper/s1_time.toml")
    sc = sc.replace(**{**overrides, "map.seed": 1000 + i, "name": f"cal-{i}"})
    result = missionsim.run_mission(sc, seed=i)
    s = result.summary
    first = result.plans.iloc[0]
    return {"i": i, "outcome": s["outcome"], "truth": s["fault_eom_true"],
            "fvar_first": float(first.plan_fvar), "fvar_executed": s["first_fvar_executed"],
            "planned_time": float(first.plan_time), "mission_time": s["mission_time"],
            "travel_steps": s["travel_steps"], "executed_ticks": s["first_executed_ticks"],
            "wall": s["wall_time_s"]}


def run(prognoser: str, n: int, weights: tuple[float, float, float], size: tuple[int, int],
        particles: int, workers: int) -> list[dict]:
    w, h = size
    overrides = {"prognosis.method": prognoser, "prognosis.particles": particles,
                 "map.width": w, "map.height": h, "vehicle.start": [min(3, w - 1), min(2, h - 1)],
                 "vehicle.goal": [w - 2, h - 1], "vehicle.sensor_range": max(w, h),
                 "cost.w_time": weights[0], "cost.w_terrain": weights[1],
                 "cost.w_prognosis": weights[2]}
    jobs = [(overrides, i) for i in range(n)]
    with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
        return list(pool.map(_one, jobs, chunksize=4))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=400)
    ap.add_argument("--prognosers", default="particle,ekf")
    ap.add_argument("--weights", default="1,0,0", help="w_time,w_terrain,w_prognosis")
    ap.add_argument("--size", default="20x16")
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    weights = tuple(float(x) for x in args.weights.split(","))
    size = tuple(int(x) for x in args.size.split("x"))
    se = math.sqrt(0.95 * 0.05 / args.missions)
    print(f"{args.missions} fully observed missions, {size[0]}x{size[1]} random maps, weights "
          f"{weights}, paper fault parameters; binomial s.e. of a fraction near 0.95: {se:.4f}")
    for prognoser in args.prognosers.split(","):
        t0 = time.perf_counter()
        rows = run(prognoser, args.missions, weights, size, args.particles, args.workers)
        ok = [r for r in rows if r["outcome"] == "goal_reached"]
        truth = np.array([r["truth"] for r in ok])
        first = np.mean(truth <= np.array([r["fvar_first"] for r in ok]))
        executed = np.mean(truth <= np.array([r["fvar_executed"] for r in ok]))
        same = np.mean([r["executed_ticks"] == r["travel_steps"] and
                        abs(r["planned_time"] - r["mission_time"]) < 1e-6 for r in ok])
        label = f"{prognoser} ({args.particles} particles)" if prognoser == "particle" else prognoser
        print(f"{label:24s} first plan {first:.4f}   executed {executed:.4f}   "
              f"missions {len(ok)}/{len(rows)}   executed = first plan in {same:.1%}   "
              f"median truth {np.median(truth):.1f}   "
              f"median wall {1000 * np.median([r['wall'] for r in ok]):.0f} ms   "
              f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
