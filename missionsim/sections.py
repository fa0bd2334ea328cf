"""The sections of a scenario as frozen dataclasses: ``[map]``, ``[vehicle]``, ``[fault]``,
``[health]``, ``[prognosis]``, ``[estimator]``, ``[cost]``, ``[planner]`` and ``[limits]``.

The defaults are those of docs/reference.md, Scenario file.  A plugin section (``fault``,
``prognosis``, ``estimator``, ``cost``) keeps its component's own keys in ``params``.  This
module imports nothing of missionsim: the plugin manager reads the built-in keys of a section
here (:func:`builtin_keys`) without importing the scenario loader.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["CostConfig", "EstimatorConfig", "FaultConfig", "HealthConfig", "LimitsConfig",
           "MapConfig", "PlannerConfig", "PrognosisConfig", "SECTIONS", "TRUTH_SHARED_KEYS",
           "TruthConfig", "VehicleConfig", "builtin_keys"]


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
    crs: str | None = None  # None: a GeoTIFF map file's own, else none
    transform: tuple[float, ...] | None = None  # a, b, c, d, e, f; None: the file's or unit


@dataclass(frozen=True)
class VehicleConfig:
    """Start and goal nodes, the candidate speeds (in tie-break order) and the sensor range."""
    start: tuple[int, int] = (3, 2)
    goal: tuple[int, int] = (18, 15)
    speeds: tuple[float, ...] = (0.2, 0.25, 0.4)
    sensor_range: int = 4


@dataclass(frozen=True)
class FaultConfig:
    """The fault model and its parameters (Paris law, docs/reference.md §2.5)."""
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
    """The prognoser, the FVaR risk level, the particle count (``particle`` only) and how the
    prediction of a plan treats the unseen cells it crosses (``unseen_terrain``: the estimator's
    point value, draws from its distribution, or a conformal calibration over simulated
    missions; docs/reference.md §2.5)."""
    method: str = "ekf"
    risk: float = 0.95
    particles: int = 1000
    unseen_terrain: str = "belief"
    terrain_samples: int = 32
    calibration_missions: int = 200
    calibration_seed: int = 0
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
    max_tick_cells: float = 10.0  # cells one health tick covers at the fastest speed
    run_seconds: float | None = None  # wall-clock seconds a mission may take (None: no limit)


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
    "planner": PlannerConfig, "limits": LimitsConfig,
}


def builtin_keys(section: str) -> tuple[str, ...]:
    """The built-in keys of a section (its dataclass's fields but ``params``)."""
    return tuple(f.name for f in dataclasses.fields(SECTIONS[section]) if f.name != "params")
