"""The plugin manager: built-ins and third-party packages through one entry-point group."""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any

import pluggy

from missionsim import hookspecs

#: Modules holding the built-in components; they register through the same hooks as any plugin.
DEFAULT_PLUGINS: tuple[str, ...] = (
    "missionsim.health.paris",
    "missionsim.health.ekf",
    "missionsim.world.estimators",
    "missionsim.planning.costs",
)

#: Component kinds, the hook that registers each, and the scenario key that picks one.
KINDS: dict[str, tuple[str, str]] = {
    "fault_model": ("missionsim_register_fault_models", "fault.model"),
    "prognoser": ("missionsim_register_prognosers", "prognosis.method"),
    "terrain_estimator": ("missionsim_register_terrain_estimators", "estimator.method"),
    "cost_function": ("missionsim_register_cost_functions", "cost.method"),
}


@dataclass
class Registry:
    """Every component the installed plugins registered, by kind and name."""

    components: dict[str, dict[str, Any]] = field(default_factory=dict)
    owners: dict[tuple[str, str], str] = field(default_factory=dict)

    def names(self, kind: str) -> list[str]:
        return sorted(self.components.get(kind, {}))

    def get(self, kind: str, name: str) -> Any:
        return self.components[kind][name]


def get_plugin_manager(load_entry_points: bool = True) -> pluggy.PluginManager:
    """Build a fresh plugin manager: the built-ins, then the ``missionsim`` entry points."""
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    for module_name in DEFAULT_PLUGINS:
        module = importlib.import_module(module_name)
        if pm.get_plugin(module_name) is None:
            pm.register(module, name=module_name)
    if load_entry_points:
        pm.load_setuptools_entrypoints(hookspecs.PROJECT)
    return pm


def collect(pm: pluggy.PluginManager) -> Registry:
    """Call every registration hook and gather the components."""
    registry = Registry()
    for kind, (hook_name, _key) in KINDS.items():
        table: dict[str, Any] = {}
        registry.components[kind] = table
        for impl in getattr(pm.hook, hook_name).get_hookimpls():
            owner = pm.get_name(impl.plugin) or repr(impl.plugin)
            impl.function(register=_registrar(registry, table, kind, owner))
    return registry


def _registrar(registry: Registry, table: dict[str, Any], kind: str, owner: str):
    def register(name: str, factory: Any) -> None:
        table[name] = factory
        registry.owners[(kind, name)] = owner
    return register


_REGISTRY: Registry | None = None


def registry() -> Registry:
    """The registry of this process, built once on first use (and rebuilt in each worker)."""
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = collect(get_plugin_manager())
    return _REGISTRY


def use(pm: pluggy.PluginManager) -> Registry:
    """Make this process use the components of ``pm`` (e.g. with extra plugins registered)."""
    global _REGISTRY
    _REGISTRY = collect(pm)
    return _REGISTRY


def reset() -> None:
    """Forget the cached registry; the next use rebuilds it from the installed plugins."""
    global _REGISTRY
    _REGISTRY = None


def available_names(kind: str) -> list[str]:
    """Names registered for a component kind (``fault_model``, ``prognoser``, ...)."""
    return registry().names(kind)
