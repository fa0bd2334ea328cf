"""The scenario schema: every built-in key's converter and rule, section by section.

:data:`SCHEMA` maps section -> key -> (converter, rule); the converters and rules come from
:mod:`missionsim.params` and the defaults from the dataclasses of :mod:`missionsim.sections`
(docs/reference.md, Scenario file, is generated from both).
"""

from __future__ import annotations

import difflib
import unicodedata
from collections.abc import Callable, Mapping
from typing import Any

from missionsim.errors import ConfigError
from missionsim.kinds import KIND_TABLE, Kind, by_section
from missionsim.params import (
    Rule,
    _all,
    _bool,
    _cmp,
    _distinct,
    _each,
    _float,
    _increasing,
    _int,
    _list_of,
    _ok,
    _one_of,
    _optional,
    _path,
    _str,
    converter_kind,
    rule_text,
)
from missionsim.sections import (
    CostConfig,
    EstimatorConfig,
    FaultConfig,
    HealthConfig,
    LimitsConfig,
    MapConfig,
    PlannerConfig,
    PrognosisConfig,
    VehicleConfig,
    builtin_keys,
)

__all__ = ["NAME_MAX", "PLUGIN_KEYS", "RANDOM_MAP_KEYS", "SCHEMA", "converter_kind",
           "dir_name_problem", "random_only_keys", "reject_unknown", "rule_text"]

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


_NODE = _list_of(_int, 2)


def _unless_none(rule: Rule) -> Rule:
    """``rule`` for a value that may be None (an optional key left unset)."""
    def check(x: Any) -> str | None:
        return None if x is None else rule(x)
    check.text = rule_text(rule)  # type: ignore[attr-defined]
    return check

def _nonempty(s: Any) -> str | None:
    return None if str(s).strip() else "must be a non-empty string (EPSG:32633, or WKT)"
_nonempty.text = "non-empty"  # type: ignore[attr-defined]


def _invertible(t: Any) -> str | None:
    """A geotransform [a, b, c, d, e, f] must be finite and map cells to an area (a e - b d)."""
    import math

    if not all(math.isfinite(v) for v in t):
        return f"must be finite, got {list(t)}"
    if t[0] * t[4] - t[1] * t[3] == 0:
        return f"maps the cells onto a line or a point (a e - b d = 0), got {list(t)}"
    return None
_invertible.text = "invertible"  # type: ignore[attr-defined]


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
        "crs": (_optional(_str), _unless_none(_nonempty)),
        "transform": (_optional(_list_of(_float, 6)), _unless_none(_invertible)),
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
        "unseen_terrain": (_str, _one_of("belief", "sampled", "conformal")),
        "terrain_samples": (_int, _all(_cmp(">=", 2), _cmp("<=", 4096))),
        "calibration_missions": (_int, _all(_cmp(">=", 20), _cmp("<=", 100000))),
        "calibration_seed": (_int, _cmp(">=", 0)),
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
        "max_tick_cells": (_float, _cmp(">", 0)),
        "run_seconds": (_optional(_float), _unless_none(_cmp(">", 0))),
    }),
}

#: The [map] keys of a random map: a map file gives the size and the terrain itself.
RANDOM_MAP_KEYS = ("width", "height", "seed", "terrain_values", "probabilities")

#: plugin-chosen keys: dotted key -> (plugin kind, words for the message); derived from
#: :data:`missionsim.kinds.KIND_TABLE`
PLUGIN_KEYS: dict[str, tuple[str, str]] = {k.dotted: (k.name, k.words) for k in KIND_TABLE}

for _sec, (_cls, _keys) in SCHEMA.items():  # the schema and the dataclasses must agree
    assert _cls is None or list(builtin_keys(_sec)) == list(_keys), _sec

#: section -> its component kind, for the plugin-chosen sections
PLUGIN_SECTIONS: dict[str, Kind] = by_section()


def random_only_keys(raster: Any) -> tuple[str, ...]:
    """The [map] keys that a map file makes meaningless: all the random map's, but for an
    elevation raster the terrain values its slope classes take."""
    if raster == "elevation":
        return tuple(k for k in RANDOM_MAP_KEYS if k != "terrain_values")
    return RANDOM_MAP_KEYS


def reject_unknown(table: Mapping, known: list[str], prefix: str, file: Any) -> None:
    """ConfigError for the first key of ``table`` not in ``known``, suggesting the closest."""
    for k in table:
        if k not in known:
            what = "unknown section" if not prefix and isinstance(table[k], Mapping) \
                else "unknown key"
            close = difflib.get_close_matches(str(k), known, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise ConfigError(file, f"{prefix}{k}", f"{what} ({hint}known: {', '.join(known)})")
