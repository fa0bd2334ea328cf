"""Run one mission: build the components by name, wire the SimPy processes, collect results."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
import simpy

from missionsim import plugins
from missionsim.errors import PluginError
from missionsim.kernel.processes import HealthMonitor, Navigator, Sensor, Vehicle
from missionsim.planning.progress import accomplished
from missionsim.planning.step import Planner
from missionsim.world.grid import Grid, grid_for
from missionsim.world.sensing import Belief

#: The scalar entries of a mission's summary.json, in order (``config`` follows them).
SUMMARY_SCALARS = ["name", "seed", "outcome", "path_length", "mission_time", "travel_steps",
                   "terrain_cost", "damage", "fault_eom_mean", "fault_eom_var", "fault_eom_true",
                   "replans", "infeasible_replans", "accomplished", "map_draws", "wall_time_s"]
STEP_COLUMNS = ["t", "x", "y", "speed", "terrain", "load", "fault_true", "measurement",
                "fault_mean", "fault_var"]
PLAN_COLUMNS = ["t", "x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
                "feasible", "cost", "plan_time", "plan_terrain", "plan_fvar",
                "plan_fault_mean", "plan_fault_var", "plan_rul",
                "plan_rul_censored", "plan_rul_censored_fraction", "mode"]


class Tick(NamedTuple):
    """One health tick, as an observer sees it: the steps.parquet row plus number and drive."""

    number: int  # ticks since the start (0: the measurement at t = 0)
    t: float
    x: float
    y: float
    speed: float
    terrain: float
    load: float
    drive: float
    fault_true: float
    measurement: float
    fault_mean: float
    fault_var: float


class Replan(NamedTuple):
    """One replan, as an observer sees it: its plans.parquet row number, time, position, decision."""

    number: int  # its row in plans.parquet
    t: float
    position: tuple[float, float]
    decision: Any


@dataclass
class MissionContext:
    """What observers see of a running mission; ``store`` is theirs for per-mission state."""

    scenario: Any
    seed: int
    grid: Grid
    belief: Belief
    fault_model: Any
    prognoser: Any
    estimator: Any
    cost_fn: Any
    env: simpy.Environment
    vehicle: Vehicle
    health: HealthMonitor
    navigator: Navigator
    store: dict = field(default_factory=dict)


class MissionResult:
    """What one mission gives: the summary (SPEC 3.4), per-tick steps and per-replan plans.

    ``steps`` and ``plans`` are DataFrames, or the mission's lists of row tuples, which become
    DataFrames on first access (a campaign that keeps only the summaries never pays for them).
    """

    def __init__(self, summary: dict, steps: pd.DataFrame | list[tuple],
                 plans: pd.DataFrame | list[tuple], grid: Grid, observed: np.ndarray,
                 replan_timing: np.ndarray | None = None) -> None:
        self.summary = summary
        self._rows = {"steps": (steps, STEP_COLUMNS), "plans": (plans, PLAN_COLUMNS)}
        self.grid = grid
        self.observed = observed
        #: (wall seconds of each replan, of which the cost-to-go field); not written to disk
        self.replan_timing = replan_timing

    @cached_property
    def steps(self) -> pd.DataFrame:
        """One row per health tick (SPEC 3.4 steps.parquet)."""
        return _frame(*self._rows["steps"])

    @cached_property
    def plans(self) -> pd.DataFrame:
        """One row per replan (SPEC 3.4 plans.parquet)."""
        return _frame(*self._rows["plans"])

    def plot(self):
        """The mission's four panels (path on the map, fault, load, speed): a matplotlib
        Figure."""
        from missionsim.report.notebook import mission_figure

        return mission_figure(self)

    def plot_prognosis(self):
        """The prognosis view: predicted end-of-mission fault and RUL at every replan against
        the truth and the critical fault (a matplotlib Figure)."""
        from missionsim.report.notebook import prognosis_figure

        return prognosis_figure(self)

    def save(self, directory, figures: bool = True):
        """Write summary.json, steps.parquet and plans.parquet into ``directory`` (and, with
        ``figures``, the report: figures/ and index.html); returns the folder."""
        from missionsim.report.notebook import save_mission

        return save_mission(self, directory, figures)

    def _repr_html_(self) -> str:
        from missionsim.report.notebook import mission_html

        return mission_html(self)

    def __repr__(self) -> str:
        s = self.summary
        return (f"MissionResult(name={s.get('name')!r}, seed={s.get('seed')}, "
                f"outcome={s.get('outcome')!r}, replans={s.get('replans')})")


def build_fault_model(scenario: Any) -> Any:
    """The fault model the scenario names; PluginError when it breaks the contract (no
    ``floor``).  Building one has no side effects, so a campaign checks it before its runs."""
    fault_model = plugins.registry().get("fault_model", scenario.fault.model)(scenario.fault)
    if not hasattr(fault_model, "floor"):
        raise PluginError(f"fault model {scenario.fault.model!r} has no attribute 'floor' (the "
                          "least value its fault can take: 0 for a crack, -inf for none; "
                          "see docs/plugins.md)")
    return fault_model


def build_components(scenario):
    """The fault model, prognoser, terrain estimator and cost function the scenario names."""
    reg = plugins.registry()
    fault_model = build_fault_model(scenario)
    prognoser = reg.get("prognoser", scenario.prognosis.method)(fault_model, scenario)
    estimator = reg.get("terrain_estimator", scenario.estimator.method)(scenario.estimator)
    cost_fn = reg.get("cost_function", scenario.cost.method)(scenario.cost)
    return fault_model, prognoser, estimator, cost_fn


def run_mission(scenario, seed: int | None = None, grid: Grid | None = None,
                field: str = "auto") -> MissionResult:
    """Simulate one mission of a validated scenario; ``seed`` overrides the scenario's noise seed.

    ``field`` picks how the cost-to-go is computed: "incremental" (D* Lite repair), "dijkstra"
    (from scratch at every replan) or "auto" (by map size); all give identical missions.
    """
    wall0 = time.perf_counter()
    seed = scenario.seed if seed is None else int(seed)
    grid = grid_for(scenario) if grid is None else grid
    fault_model, prognoser, estimator, cost_fn = build_components(scenario)
    # children 0 and 1 drive the truth and the measurements; 2 any prognoser that samples
    rng_truth, rng_meas, rng_prog = (np.random.default_rng(s)
                                     for s in np.random.SeedSequence(seed).spawn(3))
    if callable(getattr(prognoser, "seed", None)):
        prognoser.seed(rng_prog)
    observers = plugins.registry().observers()

    env = simpy.Environment()
    done = env.event()
    belief = Belief(grid, estimator)
    vehicle = Vehicle(env, grid, scenario.vehicle.start)
    sensor = Sensor(env, belief, scenario.vehicle.sensor_range)
    health = HealthMonitor(env, vehicle, fault_model, prognoser, scenario.health,
                           scenario.limits.max_steps, rng_truth, rng_meas, done)
    planner = Planner(grid, scenario, fault_model, prognoser, cost_fn, field=field)
    navigator = Navigator(env, vehicle, sensor, health, planner, fault_model,
                          scenario.vehicle.goal, done)
    mission = None
    if observers:
        mission = MissionContext(scenario, seed, grid, belief, fault_model, prognoser, estimator,
                                 cost_fn, env, vehicle, health, navigator)
        _attach(observers, mission, health, navigator)
    env.run(until=done)
    outcome = done.value

    end_time = health.arrival if outcome == "goal_reached" and health.arrival is not None else env.now
    last = health.rows[-1]
    length, terrain, damage = vehicle.driven(env.now)
    end = scenario.vehicle.goal if outcome == "goal_reached" else vehicle.state_at(env.now)[:2]
    summary = {
        "name": scenario.name,
        "seed": seed,
        "outcome": outcome,
        "path_length": length,
        "mission_time": float(end_time),
        "travel_steps": health.ticks,
        "terrain_cost": terrain,
        "damage": damage,
        "fault_eom_mean": last[8],
        "fault_eom_var": last[9],
        "fault_eom_true": last[6],
        "replans": len(navigator.plans),
        "infeasible_replans": navigator.infeasible,
        "accomplished": accomplished(grid, scenario.vehicle.start, scenario.vehicle.goal, end),
        "map_draws": grid.draws,
        "wall_time_s": time.perf_counter() - wall0,
        # the scenario this mission ran, its noise seed included: running it again repeats it
        "config": (scenario if seed == scenario.seed
                   else dataclasses.replace(scenario, seed=seed)).to_dict(),
    }
    if "missionsim_mission_finished" in observers:
        columns = plugins.observer_columns(plugins.registry(), mission, summary)
        config = summary.pop("config")  # the resolved scenario stays the last entry
        summary.update(columns)
        summary["config"] = config
    return MissionResult(summary=summary, steps=health.rows, plans=navigator.plans, grid=grid,
                         observed=belief.observed.copy(),
                         replan_timing=np.asarray(planner.timing, dtype=float).reshape(-1, 2))


def _frame(rows: pd.DataFrame | list[tuple], columns: list[str]) -> pd.DataFrame:
    """The DataFrame of a list of row tuples, built column by column (the dtypes of
    ``DataFrame.from_records``, at a fraction of its cost); a DataFrame as it is."""
    if isinstance(rows, pd.DataFrame):
        return rows
    if not rows:
        return pd.DataFrame.from_records(rows, columns=columns)
    return pd.DataFrame({name: np.array(col) for name, col in zip(columns, zip(*rows))},
                        columns=columns)


def _attach(observers: dict, mission: MissionContext, health: HealthMonitor,
            navigator: Navigator) -> None:
    """Wire the observer hooks that some plugin implements; the others cost nothing."""
    if "missionsim_mission_started" in observers:
        observers["missionsim_mission_started"](mission=mission)
    if "missionsim_tick" in observers:
        hook = observers["missionsim_tick"]
        health.on_tick = lambda row: hook(mission=mission, tick=Tick(*row))
    if "missionsim_replanned" in observers:
        hook_r = observers["missionsim_replanned"]
        navigator.on_replan = lambda i, t, pos, d: hook_r(mission=mission,
                                                           plan=Replan(i, t, pos, d))
