"""Every hook goes through pluggy: hookwrappers, ``pm.trace`` and ``add_hookcall_monitoring``
see the registration calls (``collect``) and the observer-column calls as well."""

from __future__ import annotations

import pytest

import missionsim
from missionsim import plugins
from missionsim.errors import PluginError
from missionsim.hookspecs import hookimpl


class Columns:
    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        return {"seen": 1}


class Wrapper:
    """A hookwrapper around a registration hook and the summary hook."""

    def __init__(self):
        self.calls: list[str] = []

    @hookimpl(wrapper=True)
    def missionsim_register_terrain_estimators(self, register):
        self.calls.append("register_terrain_estimators")
        return (yield)

    @hookimpl(wrapper=True)
    def missionsim_mission_finished(self, mission, summary):
        self.calls.append("mission_finished")
        results = yield
        return [{**r, "wrapped": True} for r in results]


def test_monitoring_sees_collect_and_the_observer_columns(missionsim_small_scenario):
    pm = plugins.get_plugin_manager(load_entry_points=False)
    pm.register(Columns())
    seen: list[tuple[str, list[str]]] = []
    undo = pm.add_hookcall_monitoring(
        lambda name, impls, kwargs: seen.append((name, [pm.get_name(i.plugin) for i in impls])),
        lambda outcome, name, impls, kwargs: None)
    try:
        reg = plugins.use(pm)
        names = [name for name, _ in seen]
        for hook, _key in plugins.KINDS.values():
            assert hook in names
        # one call per implementing plugin, each naming that plugin only
        estimators = [impls for name, impls in seen
                      if name == "missionsim_register_terrain_estimators"]
        assert estimators == [["missionsim.world.estimators"]]
        seen.clear()
        result = missionsim.run_mission(missionsim_small_scenario())
        assert result.summary["seen"] == 1
        finished = [impls for name, impls in seen if name == "missionsim_mission_finished"]
        assert finished == [[pm.get_name(p) for p in reg.pm.get_plugins()
                             if isinstance(p, Columns)]]
    finally:
        undo()
        plugins.reset()


def test_a_hookwrapper_wraps_registration_and_summary_calls(missionsim_use,
                                                            missionsim_small_scenario):
    wrapper = Wrapper()
    missionsim_use(wrapper, Columns())
    assert "register_terrain_estimators" in wrapper.calls
    result = missionsim.run_mission(missionsim_small_scenario())
    assert wrapper.calls.count("mission_finished") == 1
    assert result.summary["seen"] == 1 and result.summary["wrapped"] is True


def test_trace_sees_the_registration_hooks():
    pm = plugins.get_plugin_manager(load_entry_points=False)
    lines: list[str] = []
    pm.trace.root.setwriter(lines.append)
    undo = pm.enable_tracing()
    try:
        plugins.collect(pm)
    finally:
        undo()
    assert any("missionsim_register_cost_functions" in line for line in lines)


def test_a_broken_registration_still_names_its_plugin(missionsim_use):
    class Broken:
        @hookimpl
        def missionsim_register_terrain_estimators(self, register):
            raise RuntimeError("boom")

    with pytest.raises(PluginError, match=r"^plugin \S+: missionsim_register_terrain_"
                                          r"estimators raised RuntimeError: boom"):
        missionsim_use(Broken())
