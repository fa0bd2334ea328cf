"""Resource bounds: what a scenario may ask of the machine, checked before anything runs.

Each bound has a ``[limits]`` key with a default ceiling (:class:`missionsim.sections.LimitsConfig`)
that a scenario raises explicitly to run something bigger:

* ``max_cells``: the map's cells, W x H (memory grows about 600 bytes a cell);
* ``max_plan_ticks``: the health ticks of a plan that crosses the map (W + H cells) at the
  slowest speed, (W + H) / (v_min dt): the horizon of every prediction;
* ``max_replan_work``: the plan-ticks of one replan, plans x plan ticks, where the plans are the
  (candidate, speed) pairs of the sensor window: the drives matrix of a replan, 8 bytes each;
* ``max_particle_states``: particles x (plans + plan ticks) for a particle prognoser (one
  declaring ``uses_particles = True``): its end states per plan and its noise per tick.

And numbers that would overflow are rejected with the reason: a speed whose load, or whose
fault drive over one health tick, is not a finite number.  All of it is arithmetic on the
scenario's values, so a scenario that asks too much fails in milliseconds.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from missionsim.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.plugins import Registry


@dataclass(frozen=True)
class Demand:
    """What a mission of a scenario on a W x H map asks for (floats: they may be huge)."""

    cells: float
    plan_ticks: float
    plans: float
    replan_work: float
    particle_states: float


def demand(scenario: Any, width: int, height: int) -> Demand:
    """The estimates that the ``[limits]`` ceilings bound."""
    speeds = scenario.vehicle.speeds
    ticks = (width + height) / (min(speeds) * scenario.health.dt)
    ticks = float(math.ceil(ticks)) if math.isfinite(ticks) else math.inf
    reach = 2 * math.floor(scenario.vehicle.sensor_range) + 1
    window = min(float(reach) ** 2, float(width + 1) * (height + 1)) - 1
    plans = window * len(speeds)
    return Demand(cells=float(width) * height, plan_ticks=float(ticks), plans=plans,
                  replan_work=plans * ticks,
                  particle_states=float(scenario.prognosis.particles) * (plans + ticks))


def check_size(scenario: Any, width: int, height: int,
               file: str | os.PathLike | None = None) -> Demand:
    """The ceilings that need no component: cells, plan ticks and replan work (ConfigError when
    one is passed); returns the demand."""
    file = file if file is not None else scenario.source
    lim = scenario.limits
    d = demand(scenario, width, height)
    size = f"the {width}x{height} map"
    map_key = "map.file" if scenario.map.file is not None else "map.width"
    if d.cells > lim.max_cells:
        raise ConfigError(file, map_key, f"{size} has {d.cells:.0f} cells, more than "
                          f"limits.max_cells = {lim.max_cells}; raise limits.max_cells to run it")
    v, dt = min(scenario.vehicle.speeds), scenario.health.dt
    if d.plan_ticks > lim.max_plan_ticks:
        raise ConfigError(file, "vehicle.speeds", f"a plan across {size} at the slowest speed "
                          f"{v:g} takes {d.plan_ticks:.3g} health ticks of health.dt = {dt:g} s, "
                          f"more than limits.max_plan_ticks = {lim.max_plan_ticks}; raise the "
                          "speed or health.dt, or limits.max_plan_ticks")
    check_tick_distance(scenario, width, height, file)
    if d.replan_work > lim.max_replan_work:
        raise ConfigError(file, "vehicle.sensor_range", f"a replan scores {d.plans:.0f} plans "
                          f"(the candidates of the sensor window x {len(scenario.vehicle.speeds)} "
                          f"speeds) of up to {d.plan_ticks:.0f} ticks: {d.replan_work:.3g} "
                          f"plan-ticks, more than limits.max_replan_work = "
                          f"{lim.max_replan_work}; lower vehicle.sensor_range or raise "
                          "limits.max_replan_work")
    return d


def check_tick_distance(scenario: Any, width: int, height: int,
                        file: str | os.PathLike | None = None) -> None:
    """One health tick at the fastest speed may cover at most ``limits.max_tick_cells`` cells,
    and at most the map's crossing (W + H cells): the health model integrates the load once a
    tick, so a tick that spans the map (``health.dt = 1e300``, ``vehicle.speeds = [1e10]``) is
    a one-step mission with no meaning.  The key named is the one further from its default
    (by ratio): the tick or the speed."""
    from missionsim.sections import HealthConfig, VehicleConfig

    dt, v = scenario.health.dt, max(scenario.vehicle.speeds)
    cells = v * dt
    lim = scenario.limits.max_tick_cells
    most = min(float(lim), float(width + height))
    if cells <= most:
        return
    by_dt = dt / HealthConfig().dt >= v / max(VehicleConfig().speeds)
    key, words = (("health.dt", "lower health.dt") if by_dt
                  else ("vehicle.speeds", "lower the speeds"))
    ceiling = (f"limits.max_tick_cells = {lim:g}" if lim <= width + height
               else f"the {width + height} cells of a crossing of the {width}x{height} map")
    raise ConfigError(file, key, f"one health tick of health.dt = {dt:g} s at the fastest speed "
                      f"{v:g} cells/s covers {cells:.3g} cells, more than {ceiling}; {words}"
                      + (" or raise limits.max_tick_cells" if lim <= width + height else ""))


def check_bounds(scenario: Any, width: int, height: int,
                 file: str | os.PathLike | None = None, registry: Registry | None = None) -> None:
    """Raise ConfigError when a mission on a W x H map would pass a ``[limits]`` ceiling.

    ``registry`` (a :class:`missionsim.plugins.Registry`) holds the scenario's components; None:
    the default registry."""
    from missionsim import plugins

    reg = plugins.registry() if registry is None else registry
    d = check_size(scenario, width, height, file)
    lim = scenario.limits
    file = file if file is not None else scenario.source
    prognoser = reg.component("prognoser", scenario.prognosis.method)
    if getattr(prognoser, "uses_particles", False) and d.particle_states > lim.max_particle_states:
        raise ConfigError(file, "prognosis.particles", f"{scenario.prognosis.particles} particles "
                          f"x ({d.plans:.0f} plans + {d.plan_ticks:.0f} plan ticks) = "
                          f"{d.particle_states:.3g} particle states a replan, more than "
                          f"limits.max_particle_states = {lim.max_particle_states}; lower "
                          "prognosis.particles or raise limits.max_particle_states")


def check_numbers(scenario: Any, file: str | os.PathLike | None = None,
                  registry: Registry | None = None) -> None:
    """Raise ConfigError when a speed's load, or its fault drive over one health tick, on the
    heaviest passable terrain (the obstacle threshold) is not a finite number (the fault model
    from ``registry``; None: the default registry)."""
    from missionsim import plugins
    from missionsim.world.geometry import load

    reg = plugins.registry() if registry is None else registry
    file = file if file is not None else scenario.source
    speeds = np.asarray(scenario.vehicle.speeds, dtype=float)
    te = float(scenario.map.obstacle)
    with np.errstate(all="ignore"):
        loads = load(te, speeds)
    bad = np.flatnonzero(~np.isfinite(loads))
    if bad.size:
        raise ConfigError(file, "vehicle.speeds", f"speed {speeds[bad[0]]:g} gives a load that "
                          "is not a finite number (it overflows); use a physical speed")
    factory = reg.component("fault_model", scenario.fault.model)
    try:
        model = factory(scenario.fault)
    except Exception:  # a broken plugin: the mission reports it
        return
    with np.errstate(all="ignore"):
        try:
            drives = np.asarray(model.drive(loads, np.full_like(loads, scenario.health.dt)),
                                dtype=float)
        except (ArithmeticError, ValueError):  # math.pow and friends raise on overflow
            drives = np.full_like(loads, np.inf)
    bad = np.flatnonzero(~np.isfinite(drives))
    if bad.size:
        v = speeds[bad[0]]
        raise ConfigError(file, "fault", f"the fault drive of one health tick (health.dt = "
                          f"{scenario.health.dt:g} s) at speed {v:g} on terrain {te:g} is not a "
                          "finite number (it overflows); the speeds, health.dt and the fault "
                          "model's parameters must keep it finite")
    check_filter_numbers(scenario, model, float(np.max(drives)), file, factory)


#: The largest initial fault a filter takes: it squares the fault's distance to its floor (the
#: moments of a held fault), and beyond about 1.3e154 the square overflows.
FILTER_MAX = 1e150


def check_filter_numbers(scenario: Any, model: Any, drive: float,
                         file: str | os.PathLike | None = None, factory: Any = None) -> None:
    """Raise ConfigError when the filter would overflow on its first tick: an initial fault
    whose square is not finite (``fault.initial_mean = -1e300``), or one health tick of the
    fault model at the heaviest drive from the initial state (``fault.p1 = 1e300``) whose mean,
    Jacobian or predicted variance is not a finite number.  The key named is the scenario's
    own: for a tick that overflows, the first built-in fault key whose default makes it finite
    again."""
    f = scenario.fault
    if abs(f.initial_mean) > FILTER_MAX:
        raise ConfigError(file, "fault.initial_mean", f"{f.initial_mean:g} is beyond the numbers "
                          f"a filter can square (at most {FILTER_MAX:g} in magnitude); use a "
                          "physical value")
    if _tick_overflows(model, f.initial_mean, f.initial_var, f.process_var, drive):
        key = (_culprit(scenario, factory) if factory is not None else None) or "fault"
        raise ConfigError(file, key, f"one health tick of the filter overflows: at the heaviest "
                          f"drive ({drive:.3g}, the fastest speed on terrain "
                          f"{scenario.map.obstacle:g}) the fault's mean, Jacobian or variance "
                          f"from fault.initial_mean = {f.initial_mean:g} is not a finite "
                          "number; use physical fault parameters")


def _tick_overflows(model: Any, mean: float, var: float, q: float, drive: float) -> bool:
    """True when one prediction tick of the fault model from N(mean, var) at ``drive`` is not
    a number a filter can carry."""
    from missionsim.health.equations import has_states
    from missionsim.health.protocols import compiled_equation

    numbers: tuple[float, ...]
    with np.errstate(all="ignore"):
        try:
            tick = None if has_states(model) else compiled_equation(model, "linearize")
            if tick is not None:  # the filter's own first tick: the compiled scalar equation
                params = np.ascontiguousarray(model.equation_parameters(), dtype=np.float64)
                x, jac = (float(a) for a in tick(float(mean), float(var), float(drive), params))
                numbers = (x, jac, jac * jac * var + q)
            elif has_states(model):  # a model given as its equations: one tick of its state
                x0, _ = model.initialize()
                dt = 1.0
                x1 = model.next_state(np.asarray(x0, dtype=float),
                                      np.asarray(model.tick_inputs(np.asarray(drive), dt)), dt)
                numbers = tuple(np.asarray(x1, dtype=float).reshape(-1).tolist())
            elif hasattr(model, "linearize"):
                x, jac = (float(np.asarray(a, dtype=float).reshape(-1)[0])
                          for a in model.linearize(np.array([mean]), np.array([var]),
                                                   np.array([drive])))
                numbers = (x, jac, jac * jac * var + q)
            else:
                numbers = (float(np.asarray(model.mean_step(np.array([mean]), np.array([drive])),
                                            dtype=float).reshape(-1)[0]),)
        except (ArithmeticError, ValueError):
            return True
    return not all(math.isfinite(x) for x in numbers)


def _culprit(scenario: Any, factory: Any) -> str | None:
    """The first built-in fault parameter (``fault.<key>``) whose default makes the first tick
    of the model that ``factory`` builds finite again, or None."""
    import dataclasses

    from missionsim.sections import FaultConfig

    f = scenario.fault
    defaults = FaultConfig()
    numeric = [(k, getattr(defaults, k)) for k in ("p1", "p2", "p3", "initial_mean", "initial_var")
               if getattr(f, k) != getattr(defaults, k)]
    for key, default in numeric:
        try:
            model = factory(dataclasses.replace(f, **{key: default}))
            again = _drive_of(scenario, model)
        except Exception:  # a broken plugin: the mission reports it
            continue
        mean = default if key == "initial_mean" else f.initial_mean
        var = default if key == "initial_var" else f.initial_var
        if not _tick_overflows(model, mean, var, f.process_var, again):
            return f"fault.{key}"
    return None


def _drive_of(scenario: Any, model: Any) -> float:
    """The heaviest one-tick drive of ``model``: the fastest speed on the obstacle threshold."""
    from missionsim.world.geometry import load

    with np.errstate(all="ignore"):
        loads = load(float(scenario.map.obstacle), np.asarray(scenario.vehicle.speeds, float))
        return float(np.max(np.asarray(model.drive(loads, np.full_like(loads,
                                                                       scenario.health.dt)))))
