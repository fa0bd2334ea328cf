"""Scenario files (SPEC 3.2): typed, frozen, fully validated before anything runs.

A small declarative schema (:data:`SCHEMA`: section -> key -> (converter, rule)) checks every
value; the defaults live in the dataclasses below and equal SPEC 3.2.  Every problem is one
:class:`~missionsim.errors.ConfigError` naming the file and the dotted key.  A plugin section
(``fault``, ``prognosis``, ``estimator``, ``cost``) also accepts exactly the keys that its chosen
component declares (:class:`Param`), kept in the section's ``params``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import importlib
import math
import numbers
import operator
import os
import sys
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from missionsim.errors import ConfigError


@dataclass(frozen=True)
class MapConfig:
    """A random map (size, seed, terrain distribution) or a map file (``file``: a CSV whose first
    line is y = 0, or a north-up GeoTIFF holding terrain values or, with ``raster =
    "elevation"``, heights classed by slope into ``terrain_values`` at ``slope_thresholds``)."""
    width: int = 20
    height: int = 16
    seed: int = 7
    terrain_values: tuple[float, ...] = (0.1, 0.35, 0.55, 0.75, 1.0)
    probabilities: tuple[float, ...] | None = None  # None: uniform
    obstacle: float = 1.0
    file: Path | None = None  # absolute once loaded
    raster: str = "terrain"
    slope_thresholds: tuple[float, ...] = (5.0, 15.0, 25.0, 35.0)  # degrees


@dataclass(frozen=True)
class VehicleConfig:
    """Start and goal nodes, the candidate speeds (in tie-break order) and the sensor range."""
    start: tuple[int, int] = (3, 2)
    goal: tuple[int, int] = (18, 15)
    speeds: tuple[float, ...] = (0.2, 0.25, 0.4)
    sensor_range: int = 4


@dataclass(frozen=True)
class FaultConfig:
    """The fault model and its parameters (Paris law, SPEC 2.5)."""
    model: str = "paris"
    p1: float = 5e-5
    p2: float = 0.5
    p3: float = 3.0
    initial_mean: float = 0.0
    initial_var: float = 0.01
    process_var: float = 0.01
    critical: float = 500.0
    #: hold the fault at the model's physical floor (0 for a crack); false runs the paper's
    #: literal equation, which lets the fault go negative (for reproduction only)
    bounded: bool = True
    params: tuple[tuple[str, Any], ...] = ()  # the chosen model's own keys (see Param)


@dataclass(frozen=True)
class HealthConfig:
    """Health tick and measurement model."""
    dt: float = 1.0
    measurement: str = "gaussian"
    measurement_var: float = 0.01


@dataclass(frozen=True)
class PrognosisConfig:
    """The prognoser, the FVaR risk level and the particle count (``particle`` only)."""
    method: str = "ekf"
    risk: float = 0.95
    particles: int = 1000
    params: tuple[tuple[str, Any], ...] = ()  # the chosen prognoser's own keys (see Param)


@dataclass(frozen=True)
class EstimatorConfig:
    """The terrain estimator for unobserved cells."""
    method: str = "fixed"
    guess: float = 0.55
    params: tuple[tuple[str, Any], ...] = ()  # the chosen estimator's own keys (see Param)


@dataclass(frozen=True)
class CostConfig:
    """The cost function and its weights (>= 0, summing to 1)."""
    method: str = "weighted"
    w_time: float = 1.0
    w_terrain: float = 0.0
    w_prognosis: float = 0.0
    params: tuple[tuple[str, Any], ...] = ()  # the chosen cost function's own keys (see Param)


@dataclass(frozen=True)
class PlannerConfig:
    """How the cost-to-go field is built: on the 8-connected corner graph (``corner``, exact
    integer distances, repaired incrementally on large maps) or with the Field D* interpolation
    (``field_dstar``: any-angle paths across cells, recomputed at every replan); and what a replan
    does when no pair is feasible: ``accomplish`` (the pair with the least predicted remaining
    plan length at failure, the paper's degraded mode), ``survive`` (the least prognosis term,
    then the remaining length) or ``least_cost`` (every pair on J)."""
    cost_to_go: str = "corner"
    when_infeasible: str = "accomplish"


@dataclass(frozen=True)
class LimitsConfig:
    """Hard limits of a mission, and the ceilings on what it may ask of the machine (checked
    when the scenario is read, :mod:`missionsim.bounds`; raise one to run a bigger mission)."""
    max_steps: int = 10000
    max_cells: int = 4_194_304  # map cells W x H (2048 x 2048)
    max_plan_ticks: int = 100_000  # health ticks of a plan that crosses the map at the slowest speed
    max_replan_work: int = 50_000_000  # plan-ticks of one replan: (candidate, speed) plans x ticks
    max_particle_states: int = 20_000_000  # particles x (plans + plan ticks) of one replan


class _Bad(Exception):
    """A value's problem; the caller adds file and key."""


# ---- converters: raw value -> typed value, or _Bad -------------------------------------------

def _scalar(what: str, accept: Callable[[Any], bool], cast: Callable[[Any], Any],
            kind: str) -> Callable:
    def convert(v: Any) -> Any:
        if isinstance(v, bool) or not accept(v):
            raise _Bad(f"expected {what}, got {_show(v)}")
        return cast(v)
    convert.kind = kind  # type: ignore[attr-defined]  # the reference page's type column
    return convert


_int = _scalar("an integer", lambda v: isinstance(v, numbers.Integral), int, "integer")
_str = _scalar("a string", lambda v: isinstance(v, str), str, "string")
_path = _scalar("a non-empty path string",
                lambda v: isinstance(v, (str, os.PathLike)) and str(v) != "", Path, "path")
_number = _scalar("a number", lambda v: isinstance(v, numbers.Real), float, "number")


def converter_kind(conv: Any) -> str:
    """The type a converter of :data:`SCHEMA` accepts, in words."""
    return getattr(conv, "kind", "value")


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _Bad(f"expected true or false, got {_show(v)}")
    return v


def _float(v: Any) -> float:
    if not math.isfinite(x := _number(v)):
        raise _Bad(f"must be finite, got {x}")
    return x


_bool.kind = "boolean"  # type: ignore[attr-defined]
_float.kind = "number"  # type: ignore[attr-defined]


def _list_of(item: Callable[[Any], Any], length: int | None = None) -> Callable[[Any], tuple]:
    def convert(v: Any) -> tuple:
        if not isinstance(v, (list, tuple)):
            raise _Bad(f"expected a list, got {_show(v)}")
        if length is not None and len(v) != length:
            raise _Bad(f"expected a list of {length} items, got {len(v)}")
        if not v:
            raise _Bad("must not be empty")
        out = []
        for i, x in enumerate(v):
            try:
                out.append(item(x))
            except _Bad as e:
                raise _Bad(f"item {i + 1}: {e}") from None
        return tuple(out)
    items = converter_kind(item)
    convert.kind = (f"list of {length} {items}s" if length  # type: ignore[attr-defined]
                    else f"list of {items}s")
    return convert


def _optional(conv: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def convert(v: Any) -> Any:
        return None if v is None else conv(v)
    convert.kind = converter_kind(conv)  # type: ignore[attr-defined]
    return convert


def _show(v: Any) -> str:
    return f"{type(v).__name__} {v!r}"


# ---- rules: typed value -> error message or None ---------------------------------------------

Rule = Callable[[Any], "str | None"]


_OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le}


def _described(text: str, rule: Any) -> Rule:
    """A rule that says what it asks (``rule.text``, e.g. "> 0"): the reference page's bounds."""
    rule.text = text
    return rule


def rule_text(rule: Any) -> str:
    """What a rule of :data:`SCHEMA` asks, in words ("" for none)."""
    return getattr(rule, "text", "")


def _cmp(op: str, bound: float) -> Rule:
    return _described(f"{op} {bound:g}", lambda x: None if _OPS[op](x, bound)
                      else f"must be {op} {bound:g}, got {x:g}")


def _all(*rules: Rule) -> Rule:
    return _described(", ".join(t for t in map(rule_text, rules) if t),
                      lambda x: next((m for m in (r(x) for r in rules) if m), None))


def _each(rule: Rule) -> Rule:
    return _described(f"each {rule_text(rule)}", lambda xs: None if xs is None else next(
        (f"item {i + 1} {m}" for i, m in enumerate(rule(x) for x in xs) if m), None))


def _one_of(*choices: str) -> Rule:
    return _described("one of " + ", ".join(f'"{c}"' for c in choices),
                      lambda x: None if x in choices
                      else f"must be one of {', '.join(choices)}; got {x!r}")


def _distinct(xs: tuple) -> str | None:
    return None if len(set(xs)) == len(xs) else f"must not repeat a value, got {list(xs)}"


def _increasing(xs: tuple) -> str | None:
    ok = all(a < b for a, b in zip(xs, xs[1:]))
    return None if ok else f"must increase, got {list(xs)}"


_distinct.text = "no value twice"  # type: ignore[attr-defined]
_increasing.text = "increasing"  # type: ignore[attr-defined]


#: The longest folder name common file systems take (NAME_MAX, in bytes of UTF-8).
NAME_MAX = 255


def dir_name_problem(s: str) -> str | None:
    """Why ``s`` cannot be a folder name (a scenario's or campaign's ``name`` becomes
    reports/<name>/), or None."""
    if not s.strip():
        return "must be a non-empty string"
    if "/" in s or "\\" in s or s in (".", ".."):
        return f"must not contain a path separator or be '.'/'..', got {s!r}"
    control = next((c for c in s if unicodedata.category(c) == "Cc"), None)
    if control is not None:  # NUL, a newline, a tab: no folder should carry them
        return f"must not contain a control character ({control!r}), got {s!r}"
    size = len(s.encode("utf-8", "surrogatepass"))
    if size > NAME_MAX:
        return f"must be at most {NAME_MAX} bytes long (it becomes a folder name), got {size}"
    return None


_ok: Rule = lambda x: None  # noqa: E731
_NODE = _list_of(_int, 2)

#: section -> key -> (converter, rule); the empty section "" holds the top-level scalars.
SCHEMA: dict[str, tuple[type | None, dict[str, tuple[Callable, Rule]]]] = {
    "": (None, {"name": (_str, dir_name_problem), "seed": (_int, _cmp(">=", 0))}),
    "map": (MapConfig, {
        "width": (_int, _all(_cmp(">=", 1), _cmp("<=", 100000))),
        "height": (_int, _all(_cmp(">=", 1), _cmp("<=", 100000))),
        "seed": (_int, _cmp(">=", 0)),
        "terrain_values": (_list_of(_float), _each(_cmp(">=", 0))),
        "probabilities": (_optional(_list_of(_float)), _each(_cmp(">=", 0))),
        "obstacle": (_float, _cmp(">", 0)),
        "file": (_optional(_path), _ok),
        "raster": (_str, _one_of("terrain", "elevation")),
        "slope_thresholds": (_list_of(_float), _all(_each(_cmp(">", 0)), _each(_cmp("<", 90)),
                                                     _increasing)),
    }),
    "vehicle": (VehicleConfig, {
        "start": (_NODE, _each(_cmp(">=", 0))),
        "goal": (_NODE, _each(_cmp(">=", 0))),
        "speeds": (_list_of(_float), _all(_each(_cmp(">", 0)), _distinct)),
        "sensor_range": (_int, _cmp(">=", 1)),
    }),
    "fault": (FaultConfig, {
        "model": (_str, _ok),
        "p1": (_float, _cmp(">", 0)),
        "p2": (_float, _all(_cmp(">=", 0), _cmp("<", 1))),
        "p3": (_float, _cmp(">", 0)),
        "initial_mean": (_float, _ok),
        "initial_var": (_float, _cmp(">=", 0)),
        "process_var": (_float, _cmp(">=", 0)),
        "critical": (_float, _cmp(">", 0)),
        "bounded": (_bool, _ok),
    }),
    "health": (HealthConfig, {
        "dt": (_float, _cmp(">", 0)),
        "measurement": (_str, _one_of("gaussian", "paper")),
        "measurement_var": (_float, _cmp(">", 0)),
    }),
    "prognosis": (PrognosisConfig, {
        "method": (_str, _ok),
        "risk": (_float, _all(_cmp(">", 0), _cmp("<", 1))),
        "particles": (_int, _cmp(">=", 10)),
    }),
    "estimator": (EstimatorConfig, {
        "method": (_str, _ok),
        "guess": (_float, _cmp(">=", 0)),
    }),
    "cost": (CostConfig, {
        "method": (_str, _ok),
        "w_time": (_float, _cmp(">=", 0)),
        "w_terrain": (_float, _cmp(">=", 0)),
        "w_prognosis": (_float, _cmp(">=", 0)),
    }),
    "planner": (PlannerConfig, {
        "cost_to_go": (_str, _one_of("corner", "field_dstar")),
        "when_infeasible": (_str, _one_of("accomplish", "survive", "least_cost")),
    }),
    "limits": (LimitsConfig, {
        "max_steps": (_int, _cmp(">=", 1)),
        "max_cells": (_int, _cmp(">=", 1)),
        "max_plan_ticks": (_int, _cmp(">=", 1)),
        "max_replan_work": (_int, _cmp(">=", 1)),
        "max_particle_states": (_int, _cmp(">=", 1)),
    }),
}

#: The [map] keys of a random map: a map file gives the size and the terrain itself.
RANDOM_MAP_KEYS = ("width", "height", "seed", "terrain_values", "probabilities")

#: plugin-chosen keys: dotted key -> (plugin kind, words for the message)
PLUGIN_KEYS: dict[str, tuple[str, str]] = {
    "fault.model": ("fault_model", "fault model"),
    "prognosis.method": ("prognoser", "prognoser"),
    "estimator.method": ("terrain_estimator", "terrain estimator"),
    "cost.method": ("cost_function", "cost function"),
}

for _sec, (_cls, _keys) in SCHEMA.items():  # the schema and the dataclasses must agree
    assert _cls is None or [f.name for f in dataclasses.fields(_cls)
                            if f.name != "params"] == list(_keys), _sec

#: section -> (the key naming its component, plugin kind, words) for the plugin-chosen sections
_PLUGIN_SECTIONS = {d.split(".")[0]: (d.split(".")[1], kind, words)
                    for d, (kind, words) in PLUGIN_KEYS.items()}


@dataclass(frozen=True)
class Param:
    """A component's own scenario key: its default, what it means, and its bounds.

    A component factory declares its keys in a ``params`` attribute, e.g.
    ``params = {"rate": Param(0.05, "growth per unit drive", gt=0)}``; the scenario then accepts
    exactly these keys (besides the built-in ones) in the component's section, validated like
    any other key.  The type follows the default: bool, int, float, str, or a list of numbers.
    """

    default: Any
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] | None = None

    def convert(self, value: Any) -> Any:
        """The typed, checked value; raises ValueError with a one-line reason."""
        try:
            return self._convert(value)
        except _Bad as e:
            raise ValueError(str(e)) from None

    def _convert(self, value: Any) -> Any:
        d = self.default
        conv: Callable[[Any], Any]
        if isinstance(d, bool):
            conv = _bool
        elif isinstance(d, numbers.Integral):
            conv = _int
        elif isinstance(d, numbers.Real):
            conv = _float
        elif isinstance(d, str):
            conv = _str
        elif isinstance(d, (list, tuple)):
            conv = _list_of(_float)
        else:
            raise _Bad(f"unsupported parameter type {type(d).__name__}")
        v = conv(value)
        rules = [_cmp(op, b) for op, b in ((">", self.gt), (">=", self.ge), ("<", self.lt),
                                             ("<=", self.le)) if b is not None]
        if self.choices is not None:
            rules.append(_one_of(*self.choices))
        rule = _all(*rules)
        msg = (_each(rule) if isinstance(v, tuple) else rule)(v)
        if msg:
            raise _Bad(msg)
        return v


def param_values(config: Any, params: Mapping[str, Param]) -> dict[str, Any]:
    """A component's own keys: the declared defaults, overridden by ``config.params``."""
    values = {k: p.default for k, p in params.items()}
    values.update(getattr(config, "params", ()) or ())
    return values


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
    source: Path | None = field(default=None, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain JSON data (lists, str paths, None kept); no ``source``."""
        def plain(v: Any) -> Any:
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            return str(v) if isinstance(v, Path) else v
        out: dict[str, Any] = {"name": self.name, "seed": self.seed}
        for section in SCHEMA:
            if section:
                cfg = getattr(self, section)
                out[section] = {f.name: plain(getattr(cfg, f.name))
                                for f in dataclasses.fields(cfg) if f.name != "params"}
                out[section].update((k, plain(v)) for k, v in getattr(cfg, "params", ()))
        if self.map.file is not None:  # a map file's size and terrain are the file's
            for k in random_only_keys(self.map.raster):
                del out["map"][k]
        return out

    def replace(self, **dotted: Any) -> Scenario:
        """A copy with dotted keys (``{"cost.w_time": 0.5}``) changed, validated like a file."""
        base = self.to_dict()
        for section, (key, _kind, _words) in _PLUGIN_SECTIONS.items():
            new = dotted.get(f"{section}.{key}")
            if new is not None and new != getattr(getattr(self, section), key):
                for k, _ in getattr(self, section).params:  # the old component's own keys
                    base[section].pop(k, None)
        if dotted.get("map.file") is not None and self.map.file is None:  # random -> file map
            for k in random_only_keys(dotted.get("map.raster", self.map.raster)):
                base["map"].pop(k, None)
        data = apply_overrides(base, dotted, file=self.source)
        return scenario_from_mapping(data, self.source)


def load_scenario(source: str | os.PathLike | Mapping) -> Scenario:
    """Read and validate a scenario from a TOML file or an already-parsed mapping."""
    if isinstance(source, Mapping):
        return scenario_from_mapping(source, None)
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"load_scenario expects a path or a mapping, got {type(source).__name__}")
    try:
        raw = Path(source).read_bytes()
    except OSError as e:
        raise ConfigError(source, None, f"cannot read scenario file: {e.strerror or e}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ConfigError(source, None, f"malformed TOML: not UTF-8 ({e.reason})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(source, None, f"malformed TOML: {e}") from None
    return scenario_from_mapping(data, source)


def scenario_from_mapping(data: Mapping, file: str | os.PathLike | None = None) -> Scenario:
    """Validate parsed scenario data; ``file`` names errors and anchors a relative ``map.file``."""
    if not isinstance(data, Mapping):
        raise ConfigError(file, None, f"a scenario must be a table, got {type(data).__name__}")
    top = SCHEMA[""][1]
    _reject_unknown(data, [*top, *(s for s in SCHEMA if s)], "", file)
    values: dict[str, Any] = {k: _value(file, k, data[k], *top[k]) for k in top if k in data}
    values.setdefault("name", Path(file).stem if file is not None else "scenario")
    for section, (cls, keys) in SCHEMA.items():
        if cls is None or section not in data:
            continue
        raw = data[section]
        if not isinstance(raw, Mapping):
            raise ConfigError(file, section, f"must be a table, got {_show(raw)}")
        declared = _declared_params(section, raw, keys, file)
        _reject_unknown(raw, [*keys, *declared], f"{section}.", file)
        if section == "map" and raw.get("file") is not None:
            _reject_random_map_keys(raw, file)
        kwargs = {k: _value(file, f"{section}.{k}", raw[k], *keys[k]) for k in keys if k in raw}
        if declared:
            kwargs["params"] = tuple(
                (k, _param_value(file, f"{section}.{k}", raw[k], p) if k in raw else p.default)
                for k, p in declared.items())
        values[section] = cls(**kwargs)
    source = Path(file).absolute() if file is not None else None
    scenario = Scenario(**values, source=source)
    scenario = _resolve_map_file(scenario, file)
    _check_cross(scenario, file)
    return scenario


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
    except _Bad as e:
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


def _unknown_component(file: Any, dotted: str, kind: str, words: str, name: str) -> None:
    """Raise ConfigError unless a plugin provides component ``name`` of ``kind``."""
    plugins = importlib.import_module("missionsim.plugins")  # lazily: plugins import the engine
    available = list(plugins.available_names(kind))
    if name not in available:
        raise ConfigError(file, dotted, f"unknown {words} {name!r} "
                          f"(available: {', '.join(available) or 'none'})")


def _declared_params(section: str, raw: Mapping, keys: Mapping, file: Any) -> dict[str, Param]:
    """The keys that the component chosen in a plugin section declares (``params``)."""
    if section not in _PLUGIN_SECTIONS:
        return {}
    key, kind, words = _PLUGIN_SECTIONS[section]
    if key in raw:
        name = _value(file, f"{section}.{key}", raw[key], *keys[key])
    else:
        cls = SCHEMA[section][0]
        assert cls is not None
        name = getattr(cls(), key)
    _unknown_component(file, f"{section}.{key}", kind, words, name)
    plugins = importlib.import_module("missionsim.plugins")
    return dict(plugins.component_params(kind, name))


def _reject_unknown(table: Mapping, known: list[str], prefix: str, file: Any) -> None:
    for k in table:
        if k not in known:
            what = "unknown section" if not prefix and isinstance(table[k], Mapping) \
                else "unknown key"
            close = difflib.get_close_matches(str(k), known, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise ConfigError(file, f"{prefix}{k}", f"{what} ({hint}known: {', '.join(known)})")


def random_only_keys(raster: Any) -> tuple[str, ...]:
    """The [map] keys that a map file makes meaningless: all the random map's, but for an
    elevation raster the terrain values its slope classes take."""
    if raster == "elevation":
        return tuple(k for k in RANDOM_MAP_KEYS if k != "terrain_values")
    return RANDOM_MAP_KEYS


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
    if not path.is_file():
        raise ConfigError(file, "map.file", f"map file not found: {path}")
    return dataclasses.replace(sc, map=dataclasses.replace(sc.map, file=path))


def _check_cross(sc: Scenario, file: Any) -> None:
    m, v, c = sc.map, sc.vehicle, sc.cost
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
    total = c.w_time + c.w_terrain + c.w_prognosis
    if abs(total - 1.0) > 1e-9:
        raise ConfigError(file, "cost", f"w_time + w_terrain + w_prognosis must sum to 1, "
                          f"got {total:.12g}")
    plugins = importlib.import_module("missionsim.plugins")  # lazily: plugins import the engine
    for dotted, (kind, words) in PLUGIN_KEYS.items():
        section, key = dotted.split(".")
        name = getattr(getattr(sc, section), key)
        _unknown_component(file, dotted, kind, words, name)
        check = getattr(plugins.component(kind, name), "check_config", None)
        problem = check(getattr(sc, section)) if check is not None else None
        if problem:  # a component's own cross-key rule: (key, message)
            raise ConfigError(file, f"{section}.{problem[0]}", problem[1])
    bounds = importlib.import_module("missionsim.bounds")
    bounds.check_numbers(sc, file)
    if m.file is None:  # a map file's size is known once it is read (world.grid.grid_for)
        bounds.check_bounds(sc, m.width, m.height, file)


def toml_value(text: str) -> Any:
    """``text`` read as a TOML value (``0.5``, ``[0.2, 0.4]``, ``"x"``, ``true``); text that is
    not one (a bare word such as ``ekf``) is that string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
