"""The code a campaign runs, for its fingerprint: the plugins loaded and the source of every
module that provides a component the campaign chooses or an observer that watches its missions.

A plugin that comes from an installed release is named with its distribution and version; a
module that is not an installed release (an editable install, a ``MISSIONSIM_PLUGINS``
module, a plugin registered at run time) is named with the SHA-256 of its source, so an edit
between a campaign's start and its ``--resume`` is seen, as is a plugin loaded or dropped.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata as md
import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from missionsim.outputs import file_digest


def code_hashes(components: Iterable[tuple[str, str]], registry: Any = None) -> dict[str, str]:
    """What the campaign's code is: ``plugin NAME`` -> its distribution and version (or
    ``built-in`` / ``module``), and ``module NAME`` -> the SHA-256 of the source of every
    module of a chosen component or an observer that is not an installed release."""
    from missionsim import plugins

    reg = plugins.registry() if registry is None else registry
    pm = reg.pm
    code: dict[str, str] = {}
    modules: set[str] = set()
    if pm is not None:
        dists = {pm.get_name(p): f"{d.project_name} {d.version}"
                 for p, d in pm.list_plugin_distinfo()}
        for plugin in pm.get_plugins():
            name = pm.get_name(plugin) or repr(plugin)
            code[f"plugin {name}"] = dists.get(name) or (
                "built-in" if name in plugins.DEFAULT_PLUGINS else "module")
        for hook in plugins.OBSERVER_HOOKS:
            for impl in getattr(pm.hook, hook).get_hookimpls():
                modules.add(_module_name(impl.plugin))
    for kind, name in components:
        factory = reg.component(kind, name)
        if factory is not None:
            modules.add(_module_name(factory))
            owner = reg.owners.get((kind, name))
            plugin = pm.get_plugin(owner) if pm is not None and owner else None
            if plugin is not None:
                modules.add(_module_name(plugin))
    for module in sorted(m for m in modules if m):
        source = _source(module)
        if source is not None and not _released(module):
            code[f"module {module}"] = file_digest(source)
    return dict(sorted(code.items()))


def changed_code(recorded: dict[str, str], now: dict[str, str]) -> str | None:
    """One phrase naming the first difference between two code tables, or None."""
    keys = dict.fromkeys([*recorded, *now])
    for key in sorted(keys, key=lambda k: (not k.startswith("plugin "), k)):  # plugins first
        before, after = recorded.get(key), now.get(key)
        if before == after:
            continue
        kind, _, name = key.partition(" ")
        if before is None:
            return f"the {kind} {name} was not loaded when it was started"
        if after is None:
            return f"the {kind} {name} is no longer loaded"
        if kind == "module":
            return f"the source of module {name} changed since it was started"
        return f"the {kind} {name} changed from {before} to {after}"
    return None


def digest(code: dict[str, str]) -> str:
    """One SHA-256 of a code table (for the fingerprint)."""
    return hashlib.sha256(json.dumps(code, sort_keys=True).encode()).hexdigest()


def _module_name(obj: Any) -> str:
    """The module that defines ``obj`` (a module, a class, a function, an instance)."""
    if isinstance(obj, type(sys)):
        return obj.__name__
    return getattr(obj, "__module__", None) or type(obj).__module__


def _source(module: str) -> Path | None:
    file = getattr(sys.modules.get(module), "__file__", None)
    return Path(file) if file and Path(file).is_file() else None


def _released(module: str) -> bool:
    """Whether ``module`` comes from an installed distribution that is not an editable one."""
    names = _distributions().get(module.split(".")[0], [])
    return bool(names) and not any(_editable(n) for n in names)


@functools.lru_cache(maxsize=1)
def _distributions() -> dict[str, list[str]]:
    return dict(md.packages_distributions())


@functools.cache
def _editable(distribution: str) -> bool:
    """Whether a distribution is installed editable (PEP 660 ``direct_url.json``)."""
    try:
        text = md.distribution(distribution).read_text("direct_url.json")
    except md.PackageNotFoundError:
        return True
    if not text:
        return False
    try:
        return bool(json.loads(text).get("dir_info", {}).get("editable"))
    except (ValueError, AttributeError):
        return False
