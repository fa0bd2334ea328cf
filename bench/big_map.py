"""A corner-to-corner mission on a large random map: wall time, peak memory, per-replan times,
and the incremental field against scipy's Dijkstra from scratch.

    python bench/big_map.py [--size 1024] [--repeat 5] [--weights 1,0,0]

Each repetition runs in a fresh process (so the peak memory is that mission's process: Python,
numpy, numba and the mission), after a small warm-up mission in that process (numba loads its
compiled cache).  The map is the model's random map (docs/reference.md §2.1) (uniform over the paper's terrain values,
seed = repetition), start [0, 0], goal [N, N], sensor range 4, EKF prognosis, critical fault
1e12 so that the vehicle always reaches the goal.  Prints medians over the repetitions.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np


def scenario(size: int, seed: int, weights: tuple[float, float, float]) -> dict:
    return {"name": f"big{size}", "seed": seed,
            "map": {"width": size, "height": size, "seed": seed},
            "vehicle": {"start": [0, 0], "goal": [size, size], "sensor_range": 4},
            "cost": dict(zip(("w_time", "w_terrain", "w_prognosis"), weights)),
            "fault": {"critical": 1e12}}


def one(size: int, seed: int, weights, sample_every: int) -> dict:
    """Run in a child process: one mission, plus scipy from-scratch timings on sampled beliefs."""
    import resource

    import missionsim
    from missionsim.planning import step as step_mod

    missionsim.run_mission(missionsim.load_scenario(scenario(16, 0, weights)))  # warm-up
    beliefs: list[np.ndarray] = []
    inner = step_mod.Planner.step

    def spy(self, s, belief, phase, partial):
        if len(self.timing) % sample_every == 0:
            beliefs.append(belief.terrain.copy())
        return inner(self, s, belief, phase, partial)

    step_mod.Planner.step = spy
    sc = missionsim.load_scenario(scenario(size, seed, weights))
    t0 = time.perf_counter()
    result = missionsim.run_mission(sc, field="incremental")
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    step_mod.Planner.step = inner
    timing = result.replan_timing
    out = {"wall_s": wall, "peak_bytes": peak, "replans": int(len(timing)),
           "outcome": result.summary["outcome"],
           "replan_p50_ms": 1e3 * float(np.median(timing[1:, 0])),
           "replan_p99_ms": 1e3 * float(np.quantile(timing[1:, 0], 0.99)),
           "first_replan_ms": 1e3 * float(timing[0, 0]),
           "field_mean_ms": 1e3 * float(timing[1:, 1].mean())}
    out["scipy_ms"] = _scipy_from_scratch(sc, beliefs)
    return out


def _scipy_from_scratch(sc, beliefs) -> float:
    """Mean wall ms of recomputing the three speeds' fields with scipy's Dijkstra."""
    from scipy.sparse.csgraph import dijkstra

    from missionsim.kernel.mission import build_components
    from missionsim.planning.fields.reference import CornerGraph
    from missionsim.planning.step import Planner
    from missionsim.world.grid import grid_for

    grid = grid_for(sc)
    fault_model, prognoser, _, cost_fn = build_components(sc)
    planner = Planner(grid, sc, fault_model, prognoser, cost_fn, field="dijkstra")
    planner.prepare(beliefs[0])
    graph = CornerGraph(grid.width, grid.height)
    graph.quantum = planner.quantum
    times = []
    for terrain in beliefs[1:]:
        costs = graph.edge_weights(terrain, grid.obstacle, planner.speeds, cost_fn, fault_model,
                                   planner.scales)
        t0 = time.perf_counter()
        for w in costs.weight:
            graph._csr.data[:] = w[graph._csr_edge]
            dijkstra(graph._csr, directed=True, indices=planner.goal_index)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.mean(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--weights", default="1,0,0")
    ap.add_argument("--sample-every", type=int, default=100)
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    weights = tuple(float(w) for w in args.weights.split(","))
    if args.child is not None:
        print(json.dumps(one(args.size, args.child, weights, args.sample_every)))
        return
    runs = []
    for rep in range(args.repeat):
        proc = subprocess.run([sys.executable, __file__, "--size", str(args.size), "--weights",
                               args.weights, "--sample-every", str(args.sample_every),
                               "--child", str(rep)], capture_output=True, text=True, check=True)
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        print(f"  run {rep}: {runs[-1]['wall_s']:.2f} s, {runs[-1]['replans']} replans, "
              f"{runs[-1]['outcome']}", file=sys.stderr)

    def med(key):
        return statistics.median(r[key] for r in runs)

    print(f"map              {args.size}x{args.size}, weights {weights}, {args.repeat} runs")
    print(f"wall             {med('wall_s'):.2f} s (median)")
    print(f"peak memory      {med('peak_bytes') / 2 ** 30:.2f} GiB (process peak RSS)")
    print(f"replans          {med('replans'):.0f}")
    print(f"first replan     {med('first_replan_ms'):.1f} ms (the initial search)")
    print(f"replan p50       {med('replan_p50_ms'):.2f} ms")
    print(f"replan p99       {med('replan_p99_ms'):.2f} ms")
    print(f"field, incremental   {med('field_mean_ms'):.3f} ms per replan (mean)")
    print(f"field, scipy scratch {med('scipy_ms'):.1f} ms per replan (mean)")
    print(f"ratio            {med('scipy_ms') / med('field_mean_ms'):.0f}x")


if __name__ == "__main__":
    main()
