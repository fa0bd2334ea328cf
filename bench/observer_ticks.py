"""What an observer costs per health tick: the kernel's tick callback with one observer that
declares no tick columns (the combined pluggy call) and with one that returns two tick columns
(its own caller, the dict checked, the values converted).

    python bench/observer_ticks.py [--ticks 100000]

Calls the callback the health monitor would call (``MissionObservers``), on one fixed step
row, ``--ticks`` times each; prints microseconds per tick.
"""

from __future__ import annotations

import argparse
import timeit
from typing import Any

from missionsim import plugins
from missionsim.contracts import StepRow
from missionsim.hookspecs import hookimpl
from missionsim.kernel.observing import MissionObservers


class Plain:
    @hookimpl
    def missionsim_tick(self, mission: Any, tick: Any) -> None:
        return None


class TwoColumns:
    tick_columns = ["est_error", "twice_speed"]

    @hookimpl
    def missionsim_tick(self, mission: Any, tick: Any) -> dict[str, float]:
        return {"est_error": tick.fault_mean - tick.fault_true, "twice_speed": 2 * tick.speed}


class _Slot:
    on_tick: Any = None
    on_replan: Any = None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=100_000)
    n = parser.parse_args().ticks
    row = StepRow(1.0, 2.0, 3.0, 0.4, 0.5, 20.0, 1.0, 1.1, 1.05, 0.01)
    for name, obj in (("no tick columns", Plain()), ("two tick columns", TwoColumns())):
        plugins.reset()
        plugins.register(obj, "bench")
        health = _Slot()
        MissionObservers(plugins.registry(), None).attach(object(), health, _Slot())
        tick = health.on_tick
        seconds = timeit.timeit(lambda tick=tick: tick(1, row, 0.1), number=n)
        print(f"{name}: {1e6 * seconds / n:.1f} us per tick")
    plugins.reset()


if __name__ == "__main__":
    main()
