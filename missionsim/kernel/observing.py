"""The observers of one mission: the scenario's choice (``[observers] use``) of the registered
observer plugins, wired to the mission's processes, and the per-tick columns they add.

An observer plugin that declares ``tick_columns`` (a list of names, or a mapping name ->
meaning) returns from ``missionsim_tick`` a dict of numbers for some or all of them; each
column becomes a float column of the mission's steps (steps.parquet, a campaign's ``--steps``
dataset), after the built-in ones, NaN at the ticks where it gave no value.  Only missions
with observers pay for any of this (docs/plugins.md, Observers).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from missionsim import plugins
from missionsim.errors import PluginError
from missionsim.kernel.records import STEP_COLUMNS, Replan, StepRow, tick_of

__all__ = ["STEPS_IDENTITY", "MissionObservers", "declared_tick_columns"]

#: The columns a campaign's steps dataset puts before a run's steps: an observer's tick column
#: may not take them, nor a name of steps.parquet's own
STEPS_IDENTITY = ("run", "case", "replication")

TICK = "missionsim_tick"


def declared_tick_columns(plugin: Any, owner: str) -> dict[str, str]:
    """The tick columns a plugin declares (``tick_columns``): name -> meaning ("" when it gives
    names only); PluginError for a declaration that is not names, or a reserved name."""
    declared = getattr(plugin, "tick_columns", None)
    if declared is None:
        return {}
    if isinstance(declared, str) or not isinstance(declared, (Mapping, list, tuple)):
        raise PluginError(f"plugin {owner}: tick_columns must be a list of column names or a "
                          f"mapping name -> meaning, got {type(declared).__name__}")
    items = (dict(declared) if isinstance(declared, Mapping)
             else {name: "" for name in declared})
    for name in items:
        if not isinstance(name, str) or not name:
            raise PluginError(f"plugin {owner}: tick column names must be non-empty strings, "
                              f"got {name!r}")
        if name in STEP_COLUMNS or name in STEPS_IDENTITY:
            raise PluginError(f"plugin {owner}: tick column {name!r} clashes with a built-in "
                              "column of the steps (steps.parquet, a campaign's steps dataset)")
    return {name: str(meaning) for name, meaning in items.items()}


class MissionObservers:
    """The observer hooks of one mission, of the plugins its scenario chooses (``use``: None
    for every registered observer), and the values of their tick columns."""

    def __init__(self, registry: plugins.Registry, use: tuple[str, ...] | None) -> None:
        self.registry = registry
        self.use = use
        self.hooks = registry.observers(use)
        #: tick column -> its value at every tick so far
        self.columns: dict[str, list[float]] = {}

    def __bool__(self) -> bool:
        return bool(self.hooks)

    def attach(self, mission: Any, health: Any, navigator: Any) -> None:
        """Call ``missionsim_mission_started`` and wire the tick and replan hooks that some
        chosen plugin implements; the others cost nothing."""
        hooks = self.hooks
        if "missionsim_mission_started" in hooks:
            hooks["missionsim_mission_started"](mission=mission)
        if TICK in hooks:
            health.on_tick = self._tick_callback(mission)
        if "missionsim_replanned" in hooks:
            hook_r = hooks["missionsim_replanned"]
            navigator.on_replan = lambda i, t, pos, d: hook_r(mission=mission,
                                                               plan=Replan(i, t, pos, d))

    def finished(self, mission: Any, summary: dict[str, Any]) -> dict[str, Any]:
        """The chosen observers' summary columns (``missionsim_mission_finished``)."""
        if "missionsim_mission_finished" not in self.hooks:
            return {}
        return plugins.observer_columns(self.registry, mission, summary, self.use)

    def tick_columns(self) -> dict[str, np.ndarray]:
        """Every tick column: one float per health tick of the mission."""
        return {name: np.asarray(values, dtype=float) for name, values in self.columns.items()}

    # ---- the tick -------------------------------------------------------------------------

    def _tick_callback(self, mission: Any) -> Callable[[int, StepRow, float], None]:
        """What the health monitor calls at every tick: the chosen implementations of
        ``missionsim_tick`` in one call, or, when one of them declares tick columns, each on
        its own (in pluggy's order), so that its values are known to be its own."""
        pm = self.registry.pm
        assert pm is not None
        calls = []
        owners: dict[str, str] = {}
        for owner, call in reversed(plugins.per_plugin(pm, TICK)):  # pluggy's order
            if self.use is not None and owner not in self.use:
                continue
            names = tuple(declared_tick_columns(pm.get_plugin(owner), owner))
            for name in names:
                if name in owners:
                    raise PluginError(f"plugin {owner}: tick column {name!r} clashes with the "
                                      f"tick column of plugin {owners[name]}")
                owners[name] = owner
                self.columns[name] = []
            calls.append((owner, call, names, frozenset(names),
                          [self.columns[name] for name in names]))
        if not owners:
            hook = self.hooks[TICK]

            def tick_all(n: int, row: StepRow, drive: float) -> None:
                if hook(mission=mission, tick=tick_of(n, row, drive)):
                    raise PluginError(_undeclared(self._returning(mission, n, row, drive)))
            return tick_all

        def tick_each(n: int, row: StepRow, drive: float) -> None:
            tick = tick_of(n, row, drive)
            for owner, call, names, known, lists in calls:
                results = call(mission=mission, tick=tick)
                out = results[0] if results else None
                if not names:
                    if out is not None:
                        raise PluginError(_undeclared(owner))
                    continue
                if out is None:
                    for values in lists:
                        values.append(math.nan)
                    continue
                if not isinstance(out, Mapping):
                    raise PluginError(f"plugin {owner}: missionsim_tick must return a dict of "
                                      f"its tick columns or None, got {type(out).__name__}")
                if not known.issuperset(out):
                    extra = next(k for k in out if k not in known)
                    raise PluginError(f"plugin {owner}: missionsim_tick returned {extra!r}, "
                                      f"which is not one of its tick_columns "
                                      f"({', '.join(names)})")
                for name, values in zip(names, lists):
                    values.append(_number(owner, name, out.get(name)))
        return tick_each

    def _returning(self, mission: Any, n: int, row: StepRow, drive: float) -> str:
        """The first chosen plugin whose ``missionsim_tick`` returns a value (called again, on
        the error path only)."""
        pm = self.registry.pm
        assert pm is not None
        for owner, call in reversed(plugins.per_plugin(pm, TICK)):
            if (self.use is None or owner in self.use) and call(mission=mission,
                                                                 tick=tick_of(n, row, drive)):
                return owner
        return "(unknown)"


def _undeclared(owner: str) -> str:
    return (f"plugin {owner}: missionsim_tick returned a value, but the plugin declares no "
            "tick_columns (declare them to add per-tick columns to the steps; docs/plugins.md)")


def _number(owner: str, name: str, value: Any) -> float:
    """A tick column's value as a float: a number (bool and numpy numbers too), None as NaN."""
    if value is None:
        return math.nan
    if isinstance(value, numbers.Real):  # bool, int, float and numpy's numbers
        return float(value)
    raise PluginError(f"plugin {owner}: tick column {name!r} must be a number or None, got "
                      f"{type(value).__name__} {value!r}")
