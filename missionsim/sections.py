"""The sections of a scenario as frozen dataclasses: ``[map]``, ``[vehicle]``, ``[fault]``,
``[health]``, ``[prognosis]``, ``[estimator]``, ``[cost]``, ``[planner]``, ``[limits]`` and
``[observers]``.

Each built-in key is declared once, as its field: default, converter, rule, meaning, unit and
a short label (:func:`missionsim.params.key`).  The scenario schema
(:data:`missionsim.config.SCHEMA`), the reference page (docs/reference.md, Scenario file) and
the figures' axis labels (:func:`missionsim.config.key_label`) derive from these fields.  A
plugin section (``fault``, ``prognosis``, ``estimator``, ``cost``) keeps its component's own
keys in ``params``.  This module imports nothing of missionsim but :mod:`missionsim.params`: the
plugin manager reads the built-in keys of a section here (:func:`builtin_keys`) without
importing the scenario loader.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missionsim.params import (
    _all,
    _bool,
    _cmp,
    _distinct,
    _each,
    _float,
    _increasing,
    _int,
    _list_of,
    _names,
    _ok,
    _one_of,
    _optional,
    _path,
    _str,
    _unless_none,
    dir_name_problem,
    key,
    key_doc,
)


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

__all__ = ["CostConfig", "EstimatorConfig", "FaultConfig", "HealthConfig", "LimitsConfig",
           "MapConfig", "ObserversConfig", "PlannerConfig", "PrognosisConfig", "SECTIONS",
           "TRUTH_SHARED_KEYS", "TopLevel", "TruthConfig", "VehicleConfig", "builtin_keys", "declared_keys",
           "key_declarations"]


_NODE = _list_of(_int, 2)


@dataclass(frozen=True)
class TopLevel:
    """The scenario's top-level keys (not a section: the Scenario holds them itself)."""
    name: str | None = key(None, _str, dir_name_problem,
                           "the mission's name; its output folder is reports/<name>/ (default: "
                           "the file's stem)")
    seed: int = key(1, _int, _cmp(">=", 0), "noise seed of the mission: truth, measurements and "
                    "a prognoser's draws")


@dataclass(frozen=True)
class MapConfig:
    """A random map (size, seed, terrain distribution) or a map file (``file``: a CSV whose first
    line is y = 0, or a north-up GeoTIFF holding terrain values or, with ``raster =
    "elevation"``, heights classed by slope into ``terrain_values`` at ``slope_thresholds``)."""
    width: int = key(20, _int, _all(_cmp(">=", 1), _cmp("<=", 100000)),
        "random map: cells along x", "cells")
    height: int = key(16, _int, _all(_cmp(">=", 1), _cmp("<=", 100000)),
        "random map: cells along y", "cells")
    seed: int = key(7, _int, _cmp(">=", 0),
        "random map: its seed (draw k uses SeedSequence([seed, k]) until start and goal connect)")
    terrain_values: tuple[float, ...] = key(
        (0.1, 0.35, 0.55, 0.75, 1.0), _list_of(_float),
        _each(_cmp(">=", 0)),
        "the terrain values a random map draws from; with an elevation raster, the value of each "
        "slope class", "terrain")
    probabilities: tuple[float, ...] | None = key(
        None, _optional(_list_of(_float)),
        _each(_cmp(">=", 0)),
        "random map: the probability of each terrain value (absent: uniform)")  # None: uniform
    obstacle: float = key(1.0, _float, _cmp(">", 0),
        "terrain at or above this is an obstacle: no path enters its interior", "terrain")
    file: Path | None = key(None, _optional(_path), _ok,
        "a map file instead of a random map: CSV (first line y = 0) or GeoTIFF (north-up), "
        "relative to the scenario file")  # absolute once loaded
    raster: str = key("terrain", _str, _one_of("terrain", "elevation"),
        "what a GeoTIFF's band holds: terrain values, or elevation classed by slope")
    # degrees
    slope_thresholds: tuple[float, ...] = key(
        (5.0, 15.0, 25.0, 35.0), _list_of(_float),
        _all(_each(_cmp(">", 0)), _each(_cmp("<", 90)), _increasing),
        "elevation raster: slope class boundaries (one fewer than terrain_values)", "degrees")
    crs: str | None = key(None, _optional(_str), _unless_none(_nonempty),
        "the map's coordinate reference system (EPSG:32633, or WKT), written by map export and "
        "map path; unset: a GeoTIFF map file's own, else none")
    transform: tuple[float, ...] | None = key(None, _optional(_list_of(_float, 6)),
        _unless_none(_invertible),
        "the geotransform [a, b, c, d, e, f] of the north-up raster: X = a col + b row + c, "
        "Y = d col + e row + f (row 0 at the top); unset: a GeoTIFF map file's own, else unit "
        "cells with node (0, 0) at (0, 0)", "map units")


@dataclass(frozen=True)
class VehicleConfig:
    """Start and goal nodes, the candidate speeds (in tie-break order) and the sensor range."""
    start: tuple[int, int] = key((3, 2), _NODE, _each(_cmp(">=", 0)),
        "start node [x, y]", "cells")
    goal: tuple[int, int] = key((18, 15), _NODE, _each(_cmp(">=", 0)),
        "goal node [x, y]", "cells")
    speeds: tuple[float, ...] = key(
        (0.2, 0.25, 0.4), _list_of(_float),
        _all(_each(_cmp(">", 0)), _distinct),
        "the speeds a plan may drive at, in tie-break order", "cells/s")
    sensor_range: int = key(4, _int, _cmp(">=", 1),
        "the sensor sees every cell whose centre is within this (Chebyshev) of the vehicle",
        "cells", "sensor range")


@dataclass(frozen=True)
class FaultConfig:
    """The fault model and its parameters (Paris law, docs/reference.md §2.5)."""
    model: str = key("paris", _str, _ok,
        "the fault model, by name (missionsim plugins lists them)")
    p1: float = key(5e-5, _float, _cmp(">", 0),
        "Paris law coefficient: K = p1 sum L^p3 dt", "", "Paris coefficient")
    p2: float = key(0.5, _float, _all(_cmp(">=", 0), _cmp("<", 1)),
        "Paris law crack exponent: growth K max(f, 0)^p2", "", "Paris crack exponent")
    p3: float = key(3.0, _float, _cmp(">", 0),
        "Paris law load exponent", "", "Paris load exponent")
    initial_mean: float = key(0.0, _float, _ok,
        "mean of the initial fault", "fault units")
    initial_var: float = key(0.01, _float, _cmp(">=", 0),
        "variance of the initial fault", "fault units^2")
    process_var: float = key(0.01, _float, _cmp(">=", 0),
        "variance of the process noise of one health tick", "fault units^2")
    critical: float = key(500.0, _float, _cmp(">", 0),
        "the critical fault: end of life, and the feasibility bound of the predicted FVaR",
        "fault units", "critical fault")
    #: hold the fault at the model's physical floor (0 for a crack); false runs the paper's
    #: literal equation, which lets the fault go negative (for reproduction only)
    bounded: bool = key(True, _bool, _ok,
        "hold the fault at its physical floor (0); false runs the literal unbounded equation, for"
        " reproduction only")
    params: tuple[tuple[str, Any], ...] = ()  # the chosen model's own keys (see Param)


@dataclass(frozen=True)
class HealthConfig:
    """Health tick and measurement model."""
    dt: float = key(1.0, _float, _cmp(">", 0),
        "the health tick", "s")
    measurement: str = key("gaussian", _str, _one_of("gaussian", "paper"),
        "gaussian: z = f + N(0, measurement_var); paper: z uniform over mu +- 2 sigma of the "
        "estimate")
    measurement_var: float = key(0.01, _float, _cmp(">", 0),
        "measurement noise variance (and the filters' R)", "fault units^2")


@dataclass(frozen=True)
class PrognosisConfig:
    """The prognoser, the FVaR risk level, the particle count (``particle`` only) and how the
    prediction of a plan treats the unseen cells it crosses (``unseen_terrain``: the estimator's
    point value, draws from its distribution, or a conformal calibration over simulated
    missions; docs/reference.md §2.5)."""
    method: str = key("ekf", _str, _ok,
        "the prognoser, by name")
    risk: float = key(0.95, _float, _all(_cmp(">", 0), _cmp("<", 1)),
        "alpha of FVaR_alpha, the predicted fault's alpha-quantile")
    particles: int = key(1000, _int, _cmp(">=", 10),
        "particles of a particle prognoser")
    unseen_terrain: str = key("belief", _str, _one_of("belief", "sampled", "conformal"),
        "how a plan's prediction treats the unseen cells it crosses: belief (every one at the "
        "estimator's point value, the paper's), sampled (drawn from the estimator's distribution,"
        " prognosis.terrain_samples maps a replan), or conformal (the point-value prediction "
        "calibrated over prognosis.calibration_missions missions on maps drawn like the "
        "scenario's; needs a random map); §2.5")
    terrain_samples: int = key(32, _int, _all(_cmp(">=", 2), _cmp("<=", 4096)),
        "draws of the unseen cells per replan (unseen_terrain = sampled)")
    calibration_missions: int = key(200, _int, _all(_cmp(">=", 20), _cmp("<=", 100000)),
        "missions simulated on random maps to calibrate the prediction (unseen_terrain = "
        "conformal)")
    calibration_seed: int = key(0, _int, _cmp(">=", 0),
        "seed of the calibration missions' maps and noise (unseen_terrain = conformal); distinct "
        "from every map seed a scenario or campaign draws")
    params: tuple[tuple[str, Any], ...] = ()  # the chosen prognoser's own keys (see Param)


@dataclass(frozen=True)
class EstimatorConfig:
    """The terrain estimator for unobserved cells."""
    method: str = key("fixed", _str, _ok,
        "the terrain estimator of unobserved cells, by name")
    guess: float = key(0.55, _float, _cmp(">=", 0),
        "the fixed guess for unobserved cells (and the first value of the others)",
        "terrain", "terrain of unseen cells")
    params: tuple[tuple[str, Any], ...] = ()  # the chosen estimator's own keys (see Param)


@dataclass(frozen=True)
class CostConfig:
    """The cost function and its weights (>= 0, summing to 1)."""
    method: str = key("weighted", _str, _ok,
        "the cost function, by name")
    w_time: float = key(1.0, _float, _cmp(">=", 0),
        "weight of the travel time in J")
    w_terrain: float = key(0.0, _float, _cmp(">=", 0),
        "weight of the terrain cost in J")
    w_prognosis: float = key(0.0, _float, _cmp(">=", 0),
        "weight of the prognosis term (FVaR) in J; the three weights sum to 1")
    params: tuple[tuple[str, Any], ...] = ()  # the chosen cost function's own keys (see Param)


@dataclass(frozen=True)
class PlannerConfig:
    """How the cost-to-go field is built: on the 8-connected corner graph (``corner``, exact
    integer distances, repaired incrementally on large maps) or with the Field D* interpolation
    (``field_dstar``: any-angle paths across cells, recomputed at every replan); and what a replan
    does when no pair is feasible: ``accomplish`` (the pair with the least predicted remaining
    plan length at failure, the paper's degraded mode), ``survive`` (the least prognosis term,
    then the remaining length) or ``least_cost`` (every pair on J)."""
    cost_to_go: str = key("corner", _str, _one_of("corner", "field_dstar"),
        "the cost-to-go field: the 8-connected corner graph, or the Field D* interpolation")
    when_infeasible: str = key("accomplish", _str, _one_of("accomplish", "survive", "least_cost"),
        "when no plan is feasible: the least predicted remaining length at failure (accomplish), "
        "the least FVaR (survive), or every plan on J (least_cost)")


@dataclass(frozen=True)
class LimitsConfig:
    """Hard limits of a mission, and the ceilings on what it may ask of the machine (checked
    when the scenario is read, :mod:`missionsim.bounds`; raise one to run a bigger mission)."""
    max_steps: int = key(10000, _int, _cmp(">=", 1),
        "a mission ends with step_limit after this many health ticks", "ticks")
    max_cells: int = key(4_194_304, _int, _cmp(">=", 1),
        "the largest map a scenario may ask for", "cells")  # map cells W x H (2048 x 2048)
    # health ticks of a plan that crosses the map at the slowest speed
    max_plan_ticks: int = key(100_000, _int, _cmp(">=", 1),
        "the longest plan (across the map at the slowest speed)", "ticks")
    # plan-ticks of one replan: (candidate, speed) plans x ticks
    max_replan_work: int = key(50_000_000, _int, _cmp(">=", 1),
        "the most plan-ticks one replan may score", "plan-ticks")
    # particles x (plans + plan ticks) of one replan
    max_particle_states: int = key(20_000_000, _int, _cmp(">=", 1),
        "the most particle states one replan may hold")
    max_tick_cells: float = key(10.0, _float, _cmp(">", 0),
        "the most cells one health tick may cover at the fastest speed (and never more than the "
        "map's W + H)", "cells")  # cells one health tick covers at the fastest speed
    # wall-clock seconds a mission may take (None: no limit)
    run_seconds: float | None = key(None, _optional(_float), _unless_none(_cmp(">", 0)),
        "the wall time a mission may take; a run past it fails (RunTimeout) and a campaign's "
        "worker that does not stop is killed; absent: no limit", "s")


@dataclass(frozen=True)
class ObserversConfig:
    """Which observer plugins watch the scenario's missions: ``use``, their plugin names (as
    ``missionsim plugins`` lists them); None (the default): every registered observer, an empty
    list: none."""
    use: tuple[str, ...] | None = key(None, _optional(_names), _unless_none(_distinct),
        "the observer plugins that watch the scenario's missions, by plugin name (as missionsim "
        "plugins lists them); absent: every registered observer; []: none")


#: The keys every fault model shares that ``[truth]`` may set too: the real vehicle's process
#: noise and initial fault (``model``, ``critical`` and ``bounded`` stay the scenario's).
TRUTH_SHARED_KEYS = ("initial_mean", "initial_var", "process_var")


@dataclass(frozen=True)
class TruthConfig:
    """``[truth]``: fault-model parameters that hold for the ground truth only (the planner and
    the prognoser keep the scenario's), as dotted keys and typed values, e.g.
    ``(("fault.p1", 1.5e-4),)``; empty: the truth is the scenario's model."""
    values: tuple[tuple[str, Any], ...] = ()


#: section name -> its dataclass, in the order of a scenario file
SECTIONS: dict[str, type] = {
    "map": MapConfig, "vehicle": VehicleConfig, "fault": FaultConfig, "health": HealthConfig,
    "prognosis": PrognosisConfig, "estimator": EstimatorConfig, "cost": CostConfig,
    "planner": PlannerConfig, "limits": LimitsConfig, "observers": ObserversConfig,
}


def builtin_keys(section: str) -> tuple[str, ...]:
    """The built-in keys of a section (its dataclass's fields but ``params``)."""
    return tuple(f.name for f in dataclasses.fields(SECTIONS[section]) if f.name != "params")


def declared_keys(cls: type) -> dict[str, Any]:
    """The keys a section's dataclass (or :class:`TopLevel`) declares with
    :func:`missionsim.params.key`: name -> :class:`missionsim.params.KeyDoc`, in field order."""
    return {f.name: key_doc(f) for f in dataclasses.fields(cls) if f.name != "params"}


def key_declarations() -> dict[str, Any]:
    """Every built-in scenario key, dotted (``name``, ``map.width``, ...) -> its
    :class:`missionsim.params.KeyDoc`: the one declaration the schema, the reference page and
    the figures' axis labels read."""
    out = dict(declared_keys(TopLevel))
    for section, cls in SECTIONS.items():
        out.update({f"{section}.{k}": doc for k, doc in declared_keys(cls).items()})
    return out
