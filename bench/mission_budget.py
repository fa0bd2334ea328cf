"""Where a paper-size mission's time goes: compiled kernels, SimPy's events, and the Python
around them.

    python bench/mission_budget.py [SCENARIO] [--repeat N]

Runs N missions (default 100) of the scenario (default scenarios/paper/s4_weighted.toml) after
two warm-up missions, with every call from Python into a numba kernel timed (numba's
``CPUDispatcher.__call__`` wrapped; a kernel called from another kernel is inside its caller's
time), and prints per mission, as medians: the wall time, the compiled kernels' time by kernel,
the SimPy events processed, the time of as many events of a bare SimPy process (one timeout
each: what the event loop alone costs), and the rest, which is the Python of the processes, the
planner and the components: each mission's wall time without the wrapper (a run of the same
missions before) less its kernels and its bare SimPy loop.  The wrapper's share inside its own
timer (measured on an empty kernel) is taken out of the kernels' time.  The figures say what a target for the whole mission would have to take from each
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

    missions: list[collections.Counter[str]] = []  # per mission: kernel -> seconds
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
            t1 = time.perf_counter()
            spent[f"{self.py_func.__module__}.{self.py_func.__qualname__}"] += t1 - t0
            counts[0] += 1

    def counted_step(self):
        counts[1] += 1
        return base_step(self)

    CPUDispatcher.__call__ = timed_call
    simpy.Environment.step = counted_step
    try:
        inside = _wrapper_inside_cost(spent, base_call)
        for seed in seeds:
            spent.clear()
            counts[:] = [0, 0]
            walls.append(_timed(lambda s=seed: missionsim.run_mission(scenario, seed=s)))
            missions.append(collections.Counter(spent))
            calls.append(counts[0])
            events.append(counts[1])
    finally:
        CPUDispatcher.__call__ = base_call
        simpy.Environment.step = base_step

    # per mission: the kernels' time less the wrapper's share inside its timer, SimPy's loop
    # as a bare process of as many events, and the rest of the unwrapped run's wall time
    compiled = [sum(m.values()) - n * inside for m, n in zip(missions, calls)]
    bare = [_bare_simpy(n) for n in events]
    python = [p - c - b for p, c, b in zip(plain, compiled, bare)]
    names = sorted(set().union(*missions))
    med = statistics.median
    ms = 1000.0
    print(f"scenario        {scenario.name}, {args.repeat} missions")
    print(f"mission         {ms * med(plain):6.2f} ms median; {ms * med(walls):.2f} ms with the "
          f"kernels timed (the wrapper's cost)")
    print(f"compiled        {ms * med(compiled):6.2f} ms in {med(calls):.0f} calls from Python:")
    for name, values in sorted(((n, [m.get(n, 0.0) for m in missions]) for n in names),
                               key=lambda kv: -med(kv[1])):
        if med(values) * ms >= 0.01:
            print(f"  {ms * med(values):6.2f} ms  {name.removeprefix('missionsim.')}")
    print(f"SimPy events    {med(events):.0f} a mission; as many timeouts of a bare SimPy "
          f"process: {ms * med(bare):.2f} ms")
    print(f"Python          {ms * med(python):6.2f} ms (the rest: processes, planner, "
          "components)")
    print(f"                (medians of each part over the missions; the wrapper's share inside "
          f"its timer, {1e6 * inside:.2f} us a call, is taken out)")


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


@numba.njit
def _empty(x):  # pragma: no cover - compiled
    return x


def _wrapper_inside_cost(spent, base_call) -> float:
    """Seconds of the timing wrapper inside its own timer, per call: what it records for an
    empty kernel less the empty kernel's call without it."""
    _empty(1.0)
    n = 20000
    spent.clear()
    for _ in range(n):
        _empty(1.0)
    recorded = sum(spent.values()) / n
    spent.clear()
    t0 = time.perf_counter()
    for _ in range(n):
        base_call(_empty, 1.0)
    alone = (time.perf_counter() - t0) / n
    return max(recorded - alone, 0.0)


def _bare_simpy(n: int) -> float:
    """Seconds of a SimPy environment processing ``n`` events of one process's timeouts."""
    env = simpy.Environment()

    def ticks():
        for _ in range(n - 1):  # with the process's start: n events
            yield env.timeout(1.0)

    env.process(ticks())
    t0 = time.perf_counter()
    env.run()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
