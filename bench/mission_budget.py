"""Where a paper-size mission's time goes: compiled kernels, SimPy's events, and the Python
around them.

    python bench/mission_budget.py [SCENARIO] [--repeat N]

Runs N missions (default 100) of the scenario (default scenarios/paper/s4_weighted.toml) after
two warm-up missions, with every call from Python into a numba kernel timed (numba's
``CPUDispatcher.__call__`` wrapped; a kernel called from another kernel is inside its caller's
time), and prints per mission, as medians: the wall time, the compiled kernels' time by kernel,
the SimPy events processed, the time of as many events of a bare SimPy process (one timeout
each: what the event loop alone costs), and the rest, which is the Python of the processes, the
planner and the components.  The wrapper's own cost (measured on an empty kernel) is taken out
of the Python figure.  A second run of the same missions without the wrapper gives the plain
wall time.  The figures say what a target for the whole mission would have to take from each
part (docs/performance.md, "Round 6").
"""

from __future__ import annotations

import argparse
import collections
import statistics
import time
from pathlib import Path

import numba
import simpy
from numba.core.registry import CPUDispatcher

import missionsim

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios/paper/s4_weighted.toml"))
    ap.add_argument("--repeat", type=int, default=100)
    args = ap.parse_args()
    scenario = missionsim.load_scenario(args.scenario)
    seeds = range(100, 100 + args.repeat)
    for seed in (1, 2):  # warm-up: imports and the compiled cache
        missionsim.run_mission(scenario, seed=seed)

    plain = [_timed(lambda s=s: missionsim.run_mission(scenario, seed=s)) for s in seeds]

    per_kernel: dict[str, list[float]] = collections.defaultdict(list)
    calls: list[int] = []
    events: list[int] = []
    walls: list[float] = []
    spent: collections.Counter[str] = collections.Counter()
    counts = [0, 0]  # kernel calls, SimPy steps
    base_call = CPUDispatcher.__call__
    base_step = simpy.Environment.step

    def timed_call(self, *a, **k):
        t0 = time.perf_counter()
        try:
            return base_call(self, *a, **k)
        finally:
            spent[self.py_func.__qualname__] += time.perf_counter() - t0
            counts[0] += 1

    def counted_step(self):
        counts[1] += 1
        return base_step(self)

    CPUDispatcher.__call__ = timed_call
    simpy.Environment.step = counted_step
    try:
        overhead = _wrapper_cost(timed_call)
        for seed in seeds:
            spent.clear()
            counts[:] = [0, 0]
            walls.append(_timed(lambda s=seed: missionsim.run_mission(scenario, seed=s)))
            for name in set(spent) | set(per_kernel):
                per_kernel[name].append(spent.get(name, 0.0))
            calls.append(counts[0])
            events.append(counts[1])
    finally:
        CPUDispatcher.__call__ = base_call
        simpy.Environment.step = base_step

    n_events = int(statistics.median(events))
    bare = statistics.median(_bare_simpy(n_events) for _ in range(20))
    wall = statistics.median(walls)
    compiled = statistics.median(sum(v[i] for v in per_kernel.values())
                                 for i in range(len(walls)))
    n_calls = statistics.median(calls)
    python = wall - compiled - bare - n_calls * overhead
    ms = 1000.0
    print(f"scenario        {scenario.name}, {args.repeat} missions")
    print(f"mission         {ms * statistics.median(plain):6.2f} ms median (no wrapper), "
          f"{ms * wall:.2f} ms with the kernels timed")
    print(f"compiled        {ms * compiled:6.2f} ms in {n_calls:.0f} calls from Python:")
    for name, values in sorted(per_kernel.items(), key=lambda kv: -statistics.median(kv[1])):
        med = statistics.median(values)
        if med * ms >= 0.01:
            print(f"  {ms * med:6.2f} ms  {name}")
    print(f"SimPy events    {n_events} a mission; a bare SimPy process's {n_events} timeouts: "
          f"{ms * bare:.2f} ms")
    print(f"wrapper         {ms * n_calls * overhead:6.2f} ms ({1e6 * overhead:.2f} us a call)")
    print(f"Python          {ms * python:6.2f} ms (the rest: processes, planner, components)")


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


@numba.njit
def _empty(x):  # pragma: no cover - compiled
    return x


def _wrapper_cost(wrapped_call) -> float:
    """Seconds the timing wrapper adds to one call (an empty kernel, wrapped and not)."""
    _empty(1.0)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        _empty(1.0)
    with_wrapper = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(n):
        _empty.__class__.__mro__[1].__call__(_empty, 1.0)
    without = time.perf_counter() - t0
    return max(with_wrapper - without, 0.0) / n


def _bare_simpy(n: int) -> float:
    """Seconds of a SimPy environment processing ``n`` events of one process's timeouts."""
    env = simpy.Environment()

    def ticks():
        for _ in range(n - 1):
            yield env.timeout(1.0)

    env.process(ticks())
    t0 = time.perf_counter()
    env.run()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
