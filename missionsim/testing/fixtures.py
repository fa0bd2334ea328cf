"""The pytest fixtures that installing missionsim adds (entry point ``pytest11``):
``missionsim_use`` and ``missionsim_small_scenario``."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest


@pytest.fixture
def missionsim_use() -> Iterator[Callable[..., Any]]:
    """``missionsim_use(plugin, ...)``: register plugin objects for this test; undone after.

    A plugin that is registered already (the package under test, once pip-installed, comes in
    through its entry point) is used as it is, not registered twice."""
    from missionsim import plugins

    def use(*objs: Any) -> Any:
        pm = plugins.get_plugin_manager()
        for obj in objs:
            if pm.is_registered(obj):
                continue
            name = pm.get_canonical_name(obj)
            other = pm.get_plugin(name)
            if other is not None:
                raise ValueError(f"missionsim_use: another plugin is registered as {name!r} "
                                 f"({other!r}); pass that one or rename yours")
            pm.register(obj)
        return plugins.use(pm)

    try:
        yield use
    finally:
        plugins.reset()


@pytest.fixture
def missionsim_small_scenario() -> Callable[..., Any]:
    """``missionsim_small_scenario(**dotted)``: a validated scenario on a 10 x 8 random map."""
    def make(**dotted: Any) -> Any:
        from missionsim.config import apply_overrides, scenario_from_mapping

        base = {"name": "small", "seed": 3,
                "map": {"width": 10, "height": 8, "seed": 5},
                "vehicle": {"start": [1, 1], "goal": [9, 7]},
                "limits": {"max_steps": 2000}}
        return scenario_from_mapping(apply_overrides(base, dotted))
    return make
