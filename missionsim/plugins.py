"""The plugin manager: built-ins and third-party packages through one entry-point group.

Imports run one way: :mod:`missionsim.config` imports this module, which imports
:mod:`missionsim.hookspecs` and the leaf modules :mod:`missionsim.kinds`,
:mod:`missionsim.params` and :mod:`missionsim.sections`, never the scenario loader.  Every hook
is called through pluggy (``pm.hook``, or a subset of it when the caller must know which plugin
answered), so ``pm.trace``, ``pm.add_hookcall_monitoring`` and hookwrappers see every call.
"""

from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass, field
from typing import Any

import pluggy

from missionsim import hookspecs
from missionsim.columns import reserved_column
from missionsim.errors import MissionsimError, PluginError
from missionsim.errors import describe as describe_error
from missionsim.interrupts import plugin_code
from missionsim.kinds import KIND_TABLE
from missionsim.params import INT64_MAX, INT64_MIN, Param
from missionsim.sections import builtin_keys

#: Modules holding the built-in components; they register through the same hooks as any plugin.
DEFAULT_PLUGINS: tuple[str, ...] = (
    "missionsim.health.paris",
    "missionsim.health.exponential",
    "missionsim.health.battery",
    "missionsim.health.rc_battery",
    "missionsim.health.ekf",
    "missionsim.health.particle",
    "missionsim.health.adaptive",
    "missionsim.world.estimators",
    "missionsim.planning.costs",
    "missionsim.planning.risk",
)

#: Plugin names (as registered: module or entry-point names) to leave out, comma-separated.
BLOCK_ENV = "MISSIONSIM_BLOCK_PLUGINS"

#: Observer (list) hooks, called by the kernel during a mission.
OBSERVER_HOOKS: tuple[str, ...] = (
    "missionsim_mission_started",
    "missionsim_tick",
    "missionsim_replanned",
    "missionsim_mission_finished",
)

#: Component kinds, the hook that registers each, and the scenario key that picks one; derived
#: from :data:`missionsim.kinds.KIND_TABLE`.
KINDS: dict[str, tuple[str, str]] = {k.name: (k.hook, k.dotted) for k in KIND_TABLE}


@dataclass
class Registry:
    """Every component the installed plugins registered, by kind and name."""

    components: dict[str, dict[str, Any]] = field(default_factory=dict)
    owners: dict[tuple[str, str], str] = field(default_factory=dict)
    pm: pluggy.PluginManager | None = None

    def names(self, kind: str) -> list[str]:
        """The names registered for a component kind, sorted."""
        return sorted(self.components.get(kind, {}))

    def get(self, kind: str, name: str) -> Any:
        """The factory registered as ``name`` for ``kind``; KeyError when there is none."""
        return self.components[kind][name]

    def component(self, kind: str, name: str) -> Any:
        """The factory registered as ``name`` for ``kind``; None when there is none."""
        return self.components.get(kind, {}).get(name)

    def params(self, kind: str, name: str) -> dict[str, Any]:
        """The scenario keys a component declares (``params``: key -> Param); {} when none."""
        return dict(getattr(self.component(kind, name), "params", None) or {})

    def observers(self, use: tuple[str, ...] | None = None) -> dict[str, Any]:
        """The observer hooks that some plugin implements: hook name -> hook caller; with
        ``use`` (a scenario's ``observers.use``), of those plugins only.

        Looked up once per mission, so a mission without observers pays nothing per tick.
        """
        if self.pm is None:
            return {}
        pm = self.pm
        left_out = ([] if use is None else
                    [p for name, p in observer_plugins(self).items() if name not in use])
        out = {}
        for name in OBSERVER_HOOKS:
            if not any(impl.plugin not in left_out for impl in _implementations(pm, name)):
                continue
            out[name] = (pm.subset_hook_caller(name, remove_plugins=left_out) if left_out
                         else getattr(pm.hook, name))
        return out


def _implementations(pm: pluggy.PluginManager, hook_name: str) -> list[Any]:
    """The ordinary (not wrapper) implementations of a hook."""
    return [impl for impl in getattr(pm.hook, hook_name).get_hookimpls()
            if not (impl.hookwrapper or impl.wrapper)]


def observer_plugins(reg: Registry) -> dict[str, Any]:
    """The registered plugins that implement an observer hook: plugin name -> plugin, in the
    order of registration (the names a scenario's ``observers.use`` chooses from)."""
    pm = reg.pm
    if pm is None:
        return {}
    watching = {id(impl.plugin) for hook in OBSERVER_HOOKS
                for impl in _implementations(pm, hook)}
    return {str(name): plugin for name, plugin in pm.list_name_plugin()
            if plugin is not None and id(plugin) in watching}


def observer_names(reg: Registry) -> list[str]:
    """The names of the observer plugins, sorted."""
    return sorted(observer_plugins(reg))


def blocked_names() -> list[str]:
    """The plugin names that ``MISSIONSIM_BLOCK_PLUGINS`` blocks (comma-separated)."""
    return [n.strip() for n in os.environ.get(BLOCK_ENV, "").split(",") if n.strip()]


def get_plugin_manager(load_entry_points: bool = True) -> pluggy.PluginManager:
    """Build a fresh plugin manager: the built-ins, the ``missionsim`` entry points, then the
    modules named in ``MISSIONSIM_PLUGINS``."""
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    for name in blocked_names():  # MISSIONSIM_BLOCK_PLUGINS: never registered, built-ins included
        pm.set_blocked(name)
    for module_name in DEFAULT_PLUGINS:
        if pm.is_blocked(module_name):
            continue
        module = importlib.import_module(module_name)
        if pm.get_plugin(module_name) is None:
            pm.register(module, name=module_name)
    if load_entry_points:
        try:
            pm.load_setuptools_entrypoints(hookspecs.PROJECT)
        except Exception as exc:  # a broken third-party package: one line, exit 2
            raise PluginError(f"cannot load the '{hookspecs.PROJECT}' entry point "
                              f"{_broken_entry_point(pm)}: {type(exc).__name__}: {exc}") from None
    for module_name in extra_plugin_modules():  # MISSIONSIM_PLUGINS
        module = _import_extra(module_name)
        if not pm.is_registered(module) and pm.get_plugin(module_name) is None:
            pm.register(module, name=module_name)
    if load_entry_points:
        _check_blocked_names()
    return pm


def _check_blocked_names() -> None:
    """PluginError for a name in ``MISSIONSIM_BLOCK_PLUGINS`` that names no plugin (a typo
    would otherwise block nothing, silently)."""
    from importlib.metadata import entry_points

    known = {*DEFAULT_PLUGINS, *extra_plugin_modules(),
             *(ep.name for ep in entry_points(group=hookspecs.PROJECT))}
    unknown = [n for n in blocked_names() if n not in known]
    if unknown:
        raise PluginError(f"{BLOCK_ENV}: no plugin is named {unknown[0]!r} (the plugins: "
                          f"{', '.join(sorted(known))})")


#: Environment variable naming extra plugin modules (``pkg.mod,other.mod``) to register in every
#: process, campaign workers included: a way to use a plugin that is not an installed package.
PLUGINS_ENV = "MISSIONSIM_PLUGINS"


def extra_plugin_modules() -> list[str]:
    """The module names listed in ``MISSIONSIM_PLUGINS`` (comma-separated, blanks ignored)."""
    return [m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(",") if m.strip()]


def _import_extra(module_name: str) -> Any:
    """Import a ``MISSIONSIM_PLUGINS`` module.  One that is not on the import path but in the
    current folder (``./mine.py``, ``./mine/``) is imported from there, as ``python -m`` would:
    the folder is appended to ``sys.path`` (behind every other entry, so it shadows nothing),
    and a campaign's workers take it over with the rest of the path."""
    try:
        try:
            return importlib.import_module(module_name)
        except ModuleNotFoundError as e:
            top = module_name.partition(".")[0]
            here = os.getcwd()
            if e.name != top or here in sys.path or not _in_folder(here, top):
                raise
            sys.path.append(here)
            return importlib.import_module(module_name)
    except Exception as e:  # not found, or raising on import: one line, exit 2
        hint = ""
        if isinstance(e, ModuleNotFoundError) and e.name == module_name.partition(".")[0]:
            hint = (f" (looked on the import path and in the current folder {os.getcwd()}; "
                    "put the module's folder on PYTHONPATH, or run from that folder)")
        raise MissionsimError(f"{PLUGINS_ENV}: cannot import plugin module {module_name!r}: "
                              f"{type(e).__name__}: {e}{hint}") from None


def _in_folder(folder: str, top: str) -> bool:
    """Whether ``folder`` holds the module or package ``top``."""
    return (os.path.isfile(os.path.join(folder, f"{top}.py"))
            or os.path.isdir(os.path.join(folder, top)))


def _broken_entry_point(pm: pluggy.PluginManager) -> str:
    """The first entry point of the group that is neither loaded, blocked nor loadable."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=hookspecs.PROJECT):
        if pm.get_plugin(ep.name) is not None or pm.is_blocked(ep.name):
            continue
        try:
            ep.load()
        except Exception:
            dist = getattr(ep, "dist", None)
            where = f" of {dist.name} {dist.version}" if dist is not None else ""
            return f"{ep.name!r} = {ep.value!r}{where}"
    return "(unknown)"


def per_plugin(pm: pluggy.PluginManager,
               hook_name: str) -> list[tuple[str, pluggy.HookCaller]]:
    """The implementations of a hook, one caller each, in the order pluggy registered them:
    ``(plugin name, caller)``, where ``caller(**kwargs)`` calls that plugin's implementation
    through pluggy (``pm.subset_hook_caller`` without the other plugins' ordinary
    implementations; hookwrappers stay, and tracing and monitoring see the call), so that an
    error or a column can be laid at the plugin's door.  pluggy removes a plugin from a subset
    by the hook's attribute name, so an implementation registered under another name
    (``specname``) is not told apart from the others."""
    impls = [impl for impl in getattr(pm.hook, hook_name).get_hookimpls()
             if not (impl.hookwrapper or impl.wrapper)]
    out = []
    for impl in impls:
        others = [other.plugin for other in impls if other.plugin is not impl.plugin]
        owner = pm.get_name(impl.plugin) or repr(impl.plugin)
        out.append((owner, pm.subset_hook_caller(hook_name, remove_plugins=others)))
    return out


def collect(pm: pluggy.PluginManager) -> Registry:
    """Call every registration hook and gather the components."""
    registry = Registry(pm=pm)
    for kind in KIND_TABLE:
        table: dict[str, Any] = {}
        registry.components[kind.name] = table
        for owner, call in per_plugin(pm, kind.hook):
            try:
                with plugin_code():
                    call(register=_registrar(registry, table, kind.name, owner))
            except PluginError:
                raise
            except Exception as exc:  # a broken plugin: one line naming it, exit 2
                raise PluginError(f"plugin {owner}: {kind.hook} raised "
                                  f"{describe_error(exc)}") from None
    return registry


def _registrar(registry: Registry, table: dict[str, Any], kind: str,
               owner: str) -> hookspecs.Register:
    def register(name: str, factory: Any) -> None:
        if name in table:  # the winner would depend on the order of registration
            raise PluginError(f"plugin {owner}: {kind} {name!r} is already registered by "
                              f"plugin {registry.owners[(kind, name)]}")
        _check_params(kind, name, factory, owner)
        table[name] = factory
        registry.owners[(kind, name)] = owner
    return register


def _check_params(kind: str, name: str, factory: Any, owner: str) -> None:
    """A component's own keys (``params``) must be Params and not shadow built-in keys."""
    section = next(k.section for k in KIND_TABLE if k.name == kind)
    builtin = set(builtin_keys(section)) | {"params"}
    for key, param in dict(getattr(factory, "params", None) or {}).items():
        if key in builtin:
            raise PluginError(f"plugin {owner}: {kind} {name!r} declares key {section}.{key}, "
                              "which is a built-in key")
        if not isinstance(param, Param):
            raise PluginError(f"plugin {owner}: {kind} {name!r} key {section}.{key} must be a "
                              f"missionsim.config.Param, got {type(param).__name__}")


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


def register(plugin: Any, name: str | None = None) -> str:
    """Register a plugin (a module, a class or an object with hook implementations) in this
    process's registry, e.g. an observer defined in a notebook; returns its name (default: its
    ``__name__``, else its class's), the name a scenario's ``observers.use`` chooses it by.

    A campaign carries it into its workers (:func:`run_time_plugins`): a module by its name, an
    object as a copy (cloudpickle).  :func:`reset` forgets it with the rest of the registry."""
    pm = registry().pm
    assert pm is not None
    name = name or getattr(plugin, "__name__", None) or type(plugin).__name__
    other = pm.get_plugin(name)
    if other is plugin:
        return name
    if other is not None or pm.is_registered(plugin):
        what = (f"plugin {name!r} is registered already" if other is not None
                else f"this plugin is registered already as {pm.get_name(plugin)!r}")
        raise PluginError(f"cannot register {plugin!r}: {what} (pass another name=, or "
                          "missionsim.plugins.unregister it first)")
    try:
        pm.register(plugin, name=name)
    except (ValueError, pluggy.PluginValidationError) as exc:
        raise PluginError(f"plugin {name}: cannot register it: {exc}") from None
    try:
        use(pm)
    except BaseException:  # its registration hook broke: the registry stays as it was
        pm.unregister(name=name)
        raise
    return name


def unregister(name: str) -> None:
    """Take the plugin registered as ``name`` out of this process's registry."""
    pm = registry().pm
    assert pm is not None
    if pm.get_plugin(name) is None:
        raise PluginError(f"no plugin is registered as {name!r}")
    pm.unregister(name=name)
    use(pm)


def run_time_plugins(reg: Registry) -> list[tuple[str, Any]]:
    """The plugins of ``reg`` that a fresh process would not load by itself (neither a
    built-in, nor an entry point, nor a ``MISSIONSIM_PLUGINS`` module): ``(name, plugin)`` in the
    order of registration.  A campaign carries them into its workers."""
    pm = reg.pm
    if pm is None:
        return []
    dists = {id(plugin) for plugin, _ in pm.list_plugin_distinfo()}
    own = {*DEFAULT_PLUGINS, *extra_plugin_modules()}
    return [(str(name), plugin) for name, plugin in pm.list_name_plugin()
            if plugin is not None and name not in own and id(plugin) not in dists]


def observer_columns(reg: Registry, mission: Any, summary: dict,
                     use: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Call ``missionsim_mission_finished`` on every observer (with ``use``, a scenario's
    ``observers.use``: on those plugins only); their merged scalar columns.

    A column must not repeat a key of ``summary`` or another observer's column, nor take a name
    that a campaign's runs table reserves (:func:`missionsim.columns.reserved_column`), and its
    value must be a scalar (str, int, float, bool or None); otherwise :class:`PluginError`,
    raised here, when the mission hands the column over (not when a campaign assembles rows).
    """
    if reg.pm is None:
        return {}
    columns: dict[str, Any] = {}
    owners: dict[str, str] = {}
    view = dict(summary)
    hook = "missionsim_mission_finished"
    for owner, call in reversed(per_plugin(reg.pm, hook)):  # pluggy's order: last registered first
        if use is not None and owner not in use:
            continue
        results = call(mission=mission, summary=view)
        if not results:  # the implementation returned None
            continue
        out = results[0]
        if not isinstance(out, dict):
            raise PluginError(f"plugin {owner}: missionsim_mission_finished must return a dict "
                              f"or None, got {type(out).__name__}")
        for key, value in out.items():
            if not isinstance(key, str) or not key:
                raise PluginError(f"plugin {owner}: summary column names must be strings, "
                                  f"got {key!r}")
            reserved = reserved_column(key)
            if reserved:
                raise PluginError(f"plugin {owner}: summary column {key!r} is reserved: "
                                  f"{reserved}")
            if key in summary:
                raise PluginError(f"plugin {owner}: summary column {key!r} clashes with a "
                                  "built-in summary key")
            if key in owners:
                raise PluginError(f"plugin {owner}: summary column {key!r} clashes with the "
                                  f"column of plugin {owners[key]}")
            columns[key] = _scalar(owner, key, value)
            owners[key] = owner
    return columns


def _scalar(owner: str, key: str, value: Any) -> Any:
    if hasattr(value, "item") and getattr(value, "shape", None) == ():  # numpy scalars
        value = value.item()
    if isinstance(value, int) and not isinstance(value, bool) and \
            not INT64_MIN <= value <= INT64_MAX:
        raise PluginError(f"plugin {owner}: summary column {key!r} is {value}, beyond a 64-bit "
                          "integer (a table column cannot store it); return a float or text")
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    raise PluginError(f"plugin {owner}: summary column {key!r} must be a scalar "
                      f"(str, int, float, bool or None), got {type(value).__name__}")


@dataclass(frozen=True)
class PluginInfo:
    """What ``missionsim plugins`` shows of one registered plugin."""

    name: str                 # as registered with pluggy (module or entry-point name)
    origin: str               # built-in, entry point, MISSIONSIM_PLUGINS, or registered
    distribution: str | None  # the installed distribution that provides it, where known
    version: str | None
    components: tuple[tuple[str, str, str, tuple[str, ...]], ...]  # kind, name, key, own keys
    observers: tuple[str, ...]  # observer hooks it implements


def describe(reg: Registry | None = None) -> list[PluginInfo]:
    """Every registered plugin with its distribution, its components and its observer hooks."""
    import importlib.metadata as md

    reg = registry() if reg is None else reg
    pm = reg.pm
    if pm is None:
        return []
    dists = {id(plugin): dist for plugin, dist in pm.list_plugin_distinfo()}
    try:
        own_version: str | None = md.version("missionsim")
    except md.PackageNotFoundError:  # pragma: no cover - running from a source tree
        own_version = None
    extra = set(extra_plugin_modules())
    out = []
    for name, plugin in sorted(pm.list_name_plugin(), key=lambda np_: str(np_[0])):
        if plugin is None:
            continue
        dist = dists.get(id(plugin))
        if name in DEFAULT_PLUGINS:
            origin, dist_name, version = "built-in", "missionsim", own_version
        elif dist is not None:
            origin, dist_name, version = "entry point", dist.project_name, dist.version
        else:
            origin = "MISSIONSIM_PLUGINS" if name in extra else "registered"
            dist_name, version = None, None
        comps = tuple(
            (kind, comp, f"{KINDS[kind][1]} = \"{comp}\"",
             tuple(dict(getattr(reg.get(kind, comp), "params", None) or {})))
            for (kind, comp), owner in sorted(reg.owners.items()) if owner == name)
        observers = tuple(h for h in OBSERVER_HOOKS
                          if any(impl.plugin is plugin
                                 for impl in getattr(pm.hook, h).get_hookimpls()))
        out.append(PluginInfo(name, origin, dist_name, version, comps, observers))
    return out


def available_names(kind: str) -> list[str]:
    """Names registered for a component kind (``fault_model``, ``prognoser``, ...) in the
    default registry."""
    return registry().names(kind)


def component(kind: str, name: str) -> Any:
    """The factory registered as ``name`` for ``kind`` in the default registry; None when there
    is none."""
    return registry().component(kind, name)


def component_params(kind: str, name: str) -> dict[str, Any]:
    """The scenario keys a component of the default registry declares (``params``: key ->
    Param); {} when none."""
    return registry().params(kind, name)
