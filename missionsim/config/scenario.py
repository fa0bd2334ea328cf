"""A whole scenario (:class:`Scenario`) and its validation from parsed data.

Every problem is one :class:`~missionsim.errors.ConfigError` naming the file and the dotted key.
A plugin section (``fault``, ``prognosis``, ``estimator``, ``cost``) also accepts exactly the keys
that its chosen component declares (:class:`~missionsim.params.Param`), kept in the section's
``params``.  The components come from a :class:`~missionsim.plugins.Registry` passed in; without
one, from the process's default registry (:func:`missionsim.plugins.registry`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from missionsim import plugins
from missionsim.config.schema import (
    PLUGIN_KEYS,
    PLUGIN_SECTIONS,
    SCHEMA,
    random_only_keys,
    reject_unknown,
)
from missionsim.errors import ConfigError
from missionsim.params import Bad, Param, Rule, _show
from missionsim.reading import file_kind
from missionsim.sections import (
    TRUTH_SHARED_KEYS,
    CostConfig,
    EstimatorConfig,
    FaultConfig,
    HealthConfig,
    LimitsConfig,
    MapConfig,
    ObserversConfig,
    PlannerConfig,
    PrognosisConfig,
    TruthConfig,
    VehicleConfig,
)

__all__ = ["Scenario", "apply_overrides", "check_endpoints", "scenario_from_mapping",
           "truth_keys"]

#: the built-in fields of ``[fault]``
_FAULT_FIELDS = frozenset(f.name for f in dataclasses.fields(FaultConfig)) - {"params"}
#: the built-in ``[fault]`` keys that are the Paris law's coefficients: the resolved scenario
#: lists them for a model that names them in ``own_keys`` or declares no ``own_keys``
_PARIS_KEYS = ("p1", "p2", "p3")


@dataclass(frozen=True)
class Scenario:
    """A whole, validated scenario; ``source`` is the file it came from (not compared)."""
    name: str = "scenario"
    seed: int = 1
    map: MapConfig = field(default_factory=MapConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    fault: FaultConfig = field(default_factory=FaultConfig)
    health: HealthConfig = field(default_factory=HealthConfig)
    prognosis: PrognosisConfig = field(default_factory=PrognosisConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    cost: CostConfig = field(default_factory=CostConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    observers: ObserversConfig = field(default_factory=ObserversConfig)
    truth: TruthConfig = field(default_factory=TruthConfig)
    source: Path | None = field(default=None, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain JSON data (lists, str paths, None kept); no ``source``.

        Only the keys that hold for this scenario: a map file's size and terrain are the
        file's, a fault model that does not name p1, p2, p3 among its ``own_keys`` does not use
        them, and ``[observers]`` is left out when it chooses none (every observer watches)."""
        out = self._data()
        if self.map.file is not None:  # a map file's size and terrain are the file's
            for k in random_only_keys(self.map.raster):
                del out["map"][k]
        own = getattr(plugins.registry().component("fault_model", self.fault.model),
                      "own_keys", None)
        if own is not None:  # None: a model that does not say which it uses keeps them all
            for k in _PARIS_KEYS:
                if k not in own:
                    del out["fault"][k]
        if self.observers.use is None:
            del out["observers"]
        return out

    def _data(self) -> dict[str, Any]:
        """Every key of the scenario as plain JSON data (what :meth:`replace` starts from)."""
        def plain(v: Any) -> Any:
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            if isinstance(v, Mapping):  # a table-valued key (a Table)
                return {k: plain(x) for k, x in v.items()}
            return str(v) if isinstance(v, Path) else v
        out: dict[str, Any] = {"name": self.name, "seed": self.seed}
        for section in SCHEMA:
            if section:
                cfg = getattr(self, section)
                out[section] = {f.name: plain(getattr(cfg, f.name))
                                for f in dataclasses.fields(cfg) if f.name != "params"}
                out[section].update((k, plain(v)) for k, v in getattr(cfg, "params", ()))
        if self.truth.values:  # nested like the dotted keys: {"truth": {"fault": {"p1": ...}}}
            out["truth"] = apply_overrides({}, dict(self.truth.values))
        return out

    def check_map(self, width: int, height: int, file: str | os.PathLike | None = None) -> None:
        """Raise ConfigError unless a mission of this scenario can fly the ``width`` x
        ``height`` map it has just read (a ``map.file``): start and goal on it
        (:func:`check_endpoints`), no ``[limits]`` ceiling passed
        (:func:`missionsim.bounds.check_bounds`).  The map module asks the scenario
        (:func:`missionsim.world.grid.grid_for`), so that it does not import the configuration."""
        from missionsim import bounds  # on use: it imports numpy

        check_endpoints(self, width, height, file)
        bounds.check_bounds(self, width, height, file)

    def truth_fault(self) -> FaultConfig:
        """The ``[fault]`` section of the ground truth: the scenario's, with ``[truth]``'s
        values of the fault model's parameters (the scenario's own ``fault`` when none)."""
        if not self.truth.values:
            return self.fault
        new = {k.split(".", 1)[1]: v for k, v in self.truth.values}
        builtin = {k: v for k, v in new.items() if k in _FAULT_FIELDS}
        params = tuple((k, new.get(k, v)) for k, v in self.fault.params)
        return dataclasses.replace(self.fault, **builtin, params=params)

    def replace(self, **dotted: Any) -> Scenario:
        """A copy with dotted keys (``{"cost.w_time": 0.5}``, ``{"truth.fault.p1": 1e-4}``)
        changed, validated like a file (against the default registry,
        :func:`missionsim.plugins.registry`)."""
        base = self._data()
        if self.map.file is not None:  # a map file's size and terrain are the file's
            for k in random_only_keys(self.map.raster):
                del base["map"][k]
        for section, kind in PLUGIN_SECTIONS.items():
            key = kind.key
            new = dotted.get(f"{section}.{key}")
            if new is not None and new != getattr(getattr(self, section), key):
                for k, _ in getattr(self, section).params:  # the old component's own keys
                    base[section].pop(k, None)
        if dotted.get("map.file") is not None and self.map.file is None:  # random -> file map
            for k in random_only_keys(dotted.get("map.raster", self.map.raster)):
                base["map"].pop(k, None)
        data = apply_overrides(base, dotted, file=self.source)
        return scenario_from_mapping(data, self.source)


def scenario_from_mapping(data: Mapping, file: str | os.PathLike | None = None,
                          registry: plugins.Registry | None = None) -> Scenario:
    """Validate parsed scenario data; ``file`` names errors and anchors a relative ``map.file``.

    The plugin-chosen components and their own keys are looked up in ``registry`` (None: the
    process's default registry, :func:`missionsim.plugins.registry`, built only once it is
    needed).  The sections no plugin chooses are checked first, with the size bounds of a random
    map, so a scenario that asks too much fails before any plugin is imported.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(file, None, f"a scenario must be a table, got {type(data).__name__}")
    top = SCHEMA[""][1]
    reject_unknown(data, [*top, *(s for s in SCHEMA if s), "truth"], "", file)
    values: dict[str, Any] = {k: _value(file, k, data[k], *top[k]) for k in top if k in data}
    values.setdefault("name", Path(file).stem if file is not None else "scenario")
    core = [s for s in SCHEMA if s and s not in PLUGIN_SECTIONS]
    for section in core:
        if section == "vehicle":
            data = _points_to_nodes(data, values.get("map", MapConfig()), file)
        _read_section(None, data, section, values, file)
    _check_size_early(values, file)
    reg = plugins.registry() if registry is None else registry
    for section in SCHEMA:
        if section in PLUGIN_SECTIONS:
            _read_section(reg, data, section, values, file)
    if "truth" in data:
        values["truth"] = _read_truth(reg, data["truth"], values.get("fault", FaultConfig()),
                                      file)
    source = Path(file).absolute() if file is not None else None
    scenario = Scenario(**values, source=source)
    scenario = _resolve_map_file(scenario, file)
    _check_cross(reg, scenario, file)
    return scenario


def _points_to_nodes(data: Mapping, m: MapConfig, file: Any) -> Mapping:
    """``data`` with a start or goal given as a point in map coordinates (``{x = X, y = Y}``)
    replaced by the node nearest to it (:mod:`missionsim.world.georef`)."""
    raw = data.get("vehicle")
    if not isinstance(raw, Mapping) or not any(isinstance(raw.get(k), Mapping)
                                               for k in ("start", "goal")):
        return data
    from missionsim.world.georef import node_of_point, unloaded_georef

    path = None
    if m.file is not None:
        path = ((Path(file).parent if file is not None else Path.cwd()) / m.file).absolute()
        if file_kind(path) is not None:
            return data  # the map file's own error comes first, when it is resolved
    georef, width = unloaded_georef(m, path, file)
    vehicle = dict(raw)
    for key in ("start", "goal"):
        if isinstance(vehicle.get(key), Mapping):
            vehicle[key] = node_of_point(vehicle[key], georef, width, f"vehicle.{key}", file)
    return {**data, "vehicle": vehicle}


def _read_section(reg: plugins.Registry | None, data: Mapping, section: str,
                  values: dict[str, Any], file: Any) -> None:
    """Validate ``data[section]`` into ``values[section]`` (a registry for a plugin section)."""
    cls, keys = SCHEMA[section]
    if cls is None:
        return
    if section not in data:  # the defaults, with the chosen component's own keys at theirs
        declared = (_declared_params(reg, section, {}, keys, file)
                    if reg is not None and "params" in builtin_keys_of(cls) else {})
        if declared:
            values[section] = cls(params=tuple((k, p.default) for k, p in declared.items()))
        return
    raw = data[section]
    if not isinstance(raw, Mapping):
        raise ConfigError(file, section, f"must be a table, got {_show(raw)}")
    declared = _declared_params(reg, section, raw, keys, file) if reg is not None else {}
    reject_unknown(raw, [*keys, *declared], f"{section}.", file)
    if section == "map" and raw.get("file") is not None:
        _reject_random_map_keys(raw, file)
    kwargs = {k: _value(file, f"{section}.{k}", raw[k], *keys[k]) for k in keys if k in raw}
    if declared:
        kwargs["params"] = tuple(
            (k, _param_value(file, f"{section}.{k}", raw[k], p) if k in raw else p.default)
            for k, p in declared.items())
    values[section] = cls(**kwargs)


def builtin_keys_of(cls: type) -> set[str]:
    """The field names of a section's dataclass."""
    return {f.name for f in dataclasses.fields(cls)}


def truth_keys(reg: plugins.Registry, model: str) -> tuple[str, ...]:
    """The ``[fault]`` keys that ``[truth]`` may set for fault model ``model``: its parameters
    (the built-in keys it names in ``own_keys``, e.g. the Paris law's p1, p2, p3, and its
    declared ``params``), then the shared :data:`~missionsim.sections.TRUTH_SHARED_KEYS`."""
    factory = reg.component("fault_model", model)
    own = tuple(getattr(factory, "own_keys", ()))
    return (*own, *reg.params("fault_model", model), *TRUTH_SHARED_KEYS)


def _read_truth(reg: plugins.Registry, raw: Any, fault: FaultConfig, file: Any) -> TruthConfig:
    """``[truth]``: dotted keys (``"fault.p1" = 1.5e-4``, or the table ``[truth.fault]``) of the
    fault model's parameters, each checked like the ``[fault]`` key it replaces."""
    if not isinstance(raw, Mapping):
        raise ConfigError(file, "truth", f"must be a table, got {_show(raw)}")
    flat: dict[str, Any] = {}
    for key, value in _dotted_items(raw):
        if key in flat:
            raise ConfigError(file, f"truth.{key}", "is given twice (as a dotted key and in a "
                              "table); give it once")
        flat[key] = value
    allowed = truth_keys(reg, fault.model)
    declared = reg.params("fault_model", fault.model)
    out = []
    for key, value in flat.items():
        section, _, name = key.partition(".")
        dotted = f"truth.{key}"
        if section != "fault" or name not in allowed:
            raise ConfigError(file, dotted, f"is not a parameter of the fault model "
                              f"{fault.model!r}; [truth] may set only "
                              f"{', '.join('fault.' + k for k in allowed)}")
        if name in declared:
            typed = _param_value(file, dotted, value, declared[name])
        else:
            typed = _value(file, dotted, value, *SCHEMA["fault"][1][name])
        out.append((key, typed))
    return TruthConfig(tuple(out))


def _dotted_items(table: Mapping, prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for k, v in table.items():
        if isinstance(v, Mapping):
            items += _dotted_items(v, f"{prefix}{k}.")
        else:
            items.append((f"{prefix}{k}", v))
    return items


def _check_size_early(values: dict[str, Any], file: Any) -> None:
    """The ``[limits]`` bounds that need no plugin (cells, plan ticks, replan work) of a random
    map, on the sections read so far (the plugin sections' defaults stand in, unused)."""
    m = values.get("map", MapConfig())
    if m.file is not None:
        return  # a map file's size is known once it is read
    from missionsim import bounds  # on use: it imports numpy

    provisional = Scenario(**values)
    bounds.check_size(provisional, m.width, m.height, file)


def apply_overrides(data: Mapping, overrides: Mapping[str, Any],
                    file: str | os.PathLike | None = None) -> dict:
    """A deep copy of ``data`` with dotted keys (``"map.seed"``) set; validation comes later."""
    out = _plain_dict(data)
    for dotted, value in overrides.items():
        parts = str(dotted).split(".")
        if not all(parts):
            raise ConfigError(file, str(dotted), "malformed dotted key")
        node = out
        for i, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(file, str(dotted),
                                  f"unknown key ({'.'.join(parts[:i + 1])} is not a table)")
        node[parts[-1]] = copy.deepcopy(value)
    return out


def check_endpoints(scenario: Scenario, width: int, height: int,
                    file: str | os.PathLike | None = None) -> None:
    """Raise ConfigError unless start and goal are nodes of a width x height map.

    Called here for random maps; the engine calls it once it has read a ``map.file``.
    """
    file = file if file is not None else scenario.source
    for key in ("start", "goal"):
        x, y = getattr(scenario.vehicle, key)
        if not (0 <= x <= width and 0 <= y <= height):
            raise ConfigError(file, f"vehicle.{key}", f"[{x}, {y}] is off the {width}x{height} "
                              f"map (nodes 0..{width}, 0..{height})")


# ---- helpers ---------------------------------------------------------------------------------

def _value(file: Any, key: str, raw: Any, conv: Callable, rule: Rule) -> Any:
    try:
        v = conv(raw)
    except Bad as e:
        raise ConfigError(file, key, str(e)) from None
    msg = rule(v)
    if msg:
        raise ConfigError(file, key, msg)
    return v


def _param_value(file: Any, key: str, raw: Any, param: Param) -> Any:
    try:
        return param.convert(raw)
    except ValueError as e:
        raise ConfigError(file, key, str(e)) from None


def _unknown_component(reg: plugins.Registry, file: Any, dotted: str, kind: str, words: str,
                       name: str) -> None:
    """Raise ConfigError unless a plugin provides component ``name`` of ``kind``."""
    available = reg.names(kind)
    if name not in available:
        raise ConfigError(file, dotted, f"unknown {words} {name!r} "
                          f"(available: {', '.join(available) or 'none'})")


def _declared_params(reg: plugins.Registry, section: str, raw: Mapping, keys: Mapping,
                     file: Any) -> dict[str, Param]:
    """The keys that the component chosen in a plugin section declares (``params``)."""
    if section not in PLUGIN_SECTIONS:
        return {}
    key, kind = PLUGIN_SECTIONS[section].key, PLUGIN_SECTIONS[section].name
    words = PLUGIN_SECTIONS[section].words
    if key in raw:
        name = _value(file, f"{section}.{key}", raw[key], *keys[key])
    else:
        cls = SCHEMA[section][0]
        assert cls is not None
        name = getattr(cls(), key)
    _unknown_component(reg, file, f"{section}.{key}", kind, words, name)
    return reg.params(kind, name)


def _reject_random_map_keys(raw: Mapping, file: Any) -> None:
    for k in random_only_keys(raw.get("raster")):
        if k in raw:
            raise ConfigError(file, f"map.{k}", "has no effect with map.file (the map file gives "
                              "the size and the terrain); remove one of the two")


def _plain_dict(data: Mapping) -> dict:
    return {k: _plain_dict(v) if isinstance(v, Mapping) else copy.deepcopy(v)
            for k, v in data.items()}


def _resolve_map_file(sc: Scenario, file: Any) -> Scenario:
    if sc.map.file is None:
        return sc
    base = Path(file).parent if file is not None else Path.cwd()
    path = (base / sc.map.file).absolute()  # an absolute map.file stays as it is
    kind = file_kind(path)
    if kind == "missing":
        raise ConfigError(file, "map.file", f"map file not found: {path}")
    if kind is not None:  # /dev/zero, a FIFO, a folder: never opened
        raise ConfigError(file, "map.file", f"{path} is {kind}, not a map file")
    return dataclasses.replace(sc, map=dataclasses.replace(sc.map, file=path))


def _check_observers(reg: plugins.Registry, sc: Scenario, file: Any) -> None:
    """Every name in ``observers.use`` must be a registered plugin that implements an observer
    hook."""
    if sc.observers.use is None:
        return
    known = plugins.observer_names(reg)
    for i, name in enumerate(sc.observers.use):
        if name not in known:
            raise ConfigError(file, "observers.use", f"item {i + 1}: no observer plugin is named "
                              f"{name!r} (the observers: {', '.join(known) or 'none'}; "
                              "missionsim plugins lists them)")


def _check_cross(reg: plugins.Registry, sc: Scenario, file: Any) -> None:
    m, v, c = sc.map, sc.vehicle, sc.cost
    if m.raster == "elevation" and (m.file is None
                                    or Path(m.file).suffix.lower() not in (".tif", ".tiff")):
        what = "a random map" if m.file is None else f"a CSV map ({Path(m.file).name})"
        raise ConfigError(file, "map.raster", "'elevation' reads the heights of a GeoTIFF "
                          f"map.file and classes them by slope; {what} has none (drop "
                          "map.raster, or give a .tif of heights)")
    if m.raster == "elevation" and len(m.slope_thresholds) != len(m.terrain_values) - 1:
        raise ConfigError(file, "map.slope_thresholds",
                          f"has {len(m.slope_thresholds)} thresholds; {len(m.terrain_values)} "
                          f"terrain_values need {len(m.terrain_values) - 1}")
    if m.file is None:
        if m.probabilities is not None:
            if len(m.probabilities) != len(m.terrain_values):
                raise ConfigError(file, "map.probabilities",
                                  f"has {len(m.probabilities)} values but terrain_values has "
                                  f"{len(m.terrain_values)}")
            if abs(math.fsum(m.probabilities) - 1.0) > 1e-9:
                raise ConfigError(file, "map.probabilities",
                                  f"must sum to 1, got {math.fsum(m.probabilities):.12g}")
        probs = m.probabilities or (1.0,) * len(m.terrain_values)
        if all(t >= m.obstacle for t, p in zip(m.terrain_values, probs) if p > 0):
            raise ConfigError(file, "map.terrain_values", "every value that can be drawn is an "
                              f"obstacle (>= map.obstacle = {m.obstacle:g})")
        check_endpoints(sc, m.width, m.height, file)
    if v.start == v.goal:
        raise ConfigError(file, "vehicle.goal", f"equals vehicle.start {list(v.start)}")
    _check_observers(reg, sc, file)
    total = c.w_time + c.w_terrain + c.w_prognosis
    if abs(total - 1.0) > 1e-9:
        raise ConfigError(file, "cost", f"w_time + w_terrain + w_prognosis must sum to 1, "
                          f"got {total:.12g}")
    from missionsim.health.protocols import ChecksConfig, ChecksScenario, declares  # numpy

    for dotted, (kind, words) in PLUGIN_KEYS.items():
        section, key = dotted.split(".")
        name = getattr(getattr(sc, section), key)
        _unknown_component(reg, file, dotted, kind, words, name)
        component = reg.component(kind, name)
        problem = (component.check_config(getattr(sc, section))
                   if declares(component, ChecksConfig) else None)
        if problem:  # a component's own cross-key rule: (key, message)
            raise ConfigError(file, f"{section}.{problem[0]}", problem[1])
        if section == "fault" and sc.truth.values and declares(component, ChecksConfig):
            problem = component.check_config(sc.truth_fault())  # the truth's model, too
            if problem:
                raise ConfigError(file, f"truth.fault.{problem[0]}", problem[1])
        if declares(component, ChecksScenario):  # a rule across sections
            problem = component.check_scenario(sc, reg)
            if problem:
                raise ConfigError(file, problem[0], problem[1])
    from missionsim import bounds  # on use: it imports numpy
    from missionsim.health.equations import has_states

    if sc.health.measurement == "paper" and has_states(reg.component("fault_model",
                                                                     sc.fault.model)):
        raise ConfigError(file, "health.measurement", f"'paper' draws a measurement of a scalar "
                          f"fault around its estimate; fault model {sc.fault.model!r} is measured "
                          "through its outputs: use 'gaussian'")
    if sc.prognosis.unseen_terrain == "sampled":
        estimator = reg.component("terrain_estimator", sc.estimator.method)
        if not callable(getattr(estimator, "distribution", None)):
            raise ConfigError(file, "prognosis.unseen_terrain", "'sampled' draws the unseen "
                              "cells from the terrain estimator's distribution; estimator "
                              f"{sc.estimator.method!r} has none (docs/plugins.md, Terrain "
                              "estimators)")
    bounds.check_numbers(sc, file, registry=reg)
    if sc.truth.values:  # the truth's drive must be a finite number too
        try:
            bounds.check_numbers(dataclasses.replace(sc, fault=sc.truth_fault()), file,
                                 registry=reg)
        except ConfigError as err:
            raise ConfigError(file, "truth.fault", err.message) from None
    if m.file is None:  # a map file's size is known once it is read (world.grid.grid_for)
        bounds.check_bounds(sc, m.width, m.height, file, registry=reg)


