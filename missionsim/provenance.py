"""What made a result: the missionsim version and the plugin distributions a run used.

``summary.json`` and ``campaign.json`` carry a ``provenance`` entry: missionsim's version, the
Python version, and for every plugin that provided a component the scenario chose (fault
model, prognoser, terrain estimator, cost function) or an observer that watched the mission,
the plugin's name with its distribution and version (``built-in`` for missionsim's own).
"""

from __future__ import annotations

import importlib.metadata as md
import platform
from collections.abc import Iterable
from typing import Any

#: The scenario keys that choose a component: (kind, section, key).
CHOOSERS = (("fault_model", "fault", "model"), ("prognoser", "prognosis", "method"),
            ("terrain_estimator", "estimator", "method"), ("cost_function", "cost", "method"))


def missionsim_version() -> str:
    try:
        return md.version("missionsim")
    except md.PackageNotFoundError:  # pragma: no cover - a bare source tree
        from missionsim import __version__

        return __version__


def chosen_components(scenarios: Iterable[Any]) -> set[tuple[str, str]]:
    """(kind, name) of every component the scenarios choose."""
    return {(kind, getattr(getattr(sc, section), key)) for sc in scenarios
            for kind, section, key in CHOOSERS}


def provenance(components: Iterable[tuple[str, str]], registry: Any = None) -> dict[str, Any]:
    """missionsim's and Python's versions and, per plugin used (the owners of ``components``
    and every observer plugin), its distribution and version."""
    from missionsim import plugins

    reg = plugins.registry() if registry is None else registry
    used = {reg.owners[c] for c in components if c in reg.owners}
    pm = reg.pm
    dists: dict[str, str] = {}
    if pm is not None:
        for hook in plugins.OBSERVER_HOOKS:
            for impl in getattr(pm.hook, hook).get_hookimpls():
                used.add(pm.get_name(impl.plugin) or repr(impl.plugin))
        for plugin, dist in pm.list_plugin_distinfo():
            name = pm.get_name(plugin)
            if name is not None:
                dists[name] = f"{dist.project_name} {dist.version}"
    listed = {name: ("built-in" if name in plugins.DEFAULT_PLUGINS
                     else dists.get(name, "not installed (registered at run time)"))
              for name in sorted(used)}
    return {"missionsim": missionsim_version(), "python": platform.python_version(),
            "plugins": listed}
