"""Run one mission: build the components by name, wire the SimPy processes, collect results.

:func:`run_mission` gives a :class:`MissionResult`: the summary (docs/reference.md, Output
files, summary.json) and the step and plan records, which become the steps and plans tables.
"""

from __future__ import annotations

import dataclasses
import operator
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from missionsim import plugins, presenters
from missionsim.errors import PluginError
from missionsim.health import calibration
from missionsim.health.calibration import REPLAN_FIELDS
from missionsim.health.equations import has_states
from missionsim.health.protocols import SeededPrognoser, UsesTerrainValues, implements
from missionsim.interrupts import plugin_code, time_limit
from missionsim.kernel.conformal import planner_arguments, prepare_scenario
from missionsim.kernel.observing import MissionObservers
from missionsim.kernel.processes import HealthMonitor, Navigator, Sensor, StateMonitor, Vehicle
from missionsim.kernel.records import (
    PLAN_COLUMNS,
    STEP_COLUMNS,
    PlanRow,
    Replan,
    StepRow,
    Tick,
)
from missionsim.planning.progress import accomplished
from missionsim.planning.step import Planner
from missionsim.world.grid import Grid, grid_for
from missionsim.world.sensing import Belief

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

    from missionsim.config import Scenario
    from missionsim.planning.uncertainty import CalibrationTable

#: ``Tick`` and ``Replan``, what observers see, are defined with the other records
__all__ = ["SUMMARY_SCALARS", "STEP_COLUMNS", "PLAN_COLUMNS", "Tick", "Replan", "MissionContext",
           "MissionResult", "build_fault_model", "build_components", "build_truth_model",
           "run_mission"]

#: The scalar entries of a mission's summary.json, in order (``config`` follows them).
SUMMARY_SCALARS = ["name", "seed", "outcome", "path_length", "mission_time", "travel_steps",
                   "terrain_cost", "damage", "fault_eom_mean", "fault_eom_var", "fault_eom_true",
                   "replans", "infeasible_replans", "accomplished", *calibration.SUMMARY_KEYS,
                   "map_draws", "wall_time_s"]


@dataclass
class MissionContext:
    """What observers see of a running mission (a :class:`missionsim.contracts.MissionView`);
    ``store`` is theirs for per-mission state."""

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
    """What one mission gives: the summary (docs/reference.md, Output files), per-tick steps
    and per-replan plans.

    ``steps`` and ``plans`` are DataFrames, or the mission's lists of records (step rows and
    plan rows of :mod:`missionsim.kernel.records`), which become DataFrames on first access (a
    campaign that keeps only the summaries never pays for them).  ``tick_columns`` are the
    observers' per-tick columns (name -> one value per step row), after the built-in ones.

    Drawing and saving are the report's (:mod:`missionsim.report.notebook`): the methods that
    do them ask :mod:`missionsim.presenters`, so that the kernel does not import the report.
    """

    def __init__(self, summary: dict, steps: pd.DataFrame | list[StepRow],
                 plans: pd.DataFrame | list[PlanRow], grid: Grid, observed: np.ndarray | None,
                 replan_timing: np.ndarray | None = None,
                 step_extras: tuple[list[str], list[tuple]] | None = None,
                 tick_columns: dict[str, np.ndarray] | None = None) -> None:
        self.summary = summary
        #: a state model's columns of steps (state.*, input.*, output.*) and their rows
        self._step_extras = step_extras
        self._tick_columns = tick_columns or {}
        self._rows: dict[str, tuple[pd.DataFrame | list, list[str]]] = {
            "steps": (steps, STEP_COLUMNS), "plans": (plans, PLAN_COLUMNS)}
        self.grid = grid
        self.observed = observed
        #: (wall seconds of each replan, of which the cost-to-go field); not written to disk
        self.replan_timing = replan_timing

    @cached_property
    def steps(self) -> pd.DataFrame:
        """One row per health tick (docs/reference.md, Output files: steps.parquet); a model
        given as its equations adds its ``state.*``, ``input.*`` and ``output.*`` columns, and
        the observers' tick columns come last."""
        frame = _frame(*self._rows["steps"])
        if self._step_extras is not None:
            columns, rows = self._step_extras
            values = np.array(rows, dtype=float).reshape(len(rows), len(columns))
            for k, name in enumerate(columns):
                frame[name] = values[:, k]
        for name, values in self._tick_columns.items():
            frame[name] = values
        return frame

    @cached_property
    def plans(self) -> pd.DataFrame:
        """One row per replan (docs/reference.md, Output files: plans.parquet)."""
        return _frame(*self._rows["plans"])

    def table(self, name: str) -> pa.Table:
        """The ``steps`` or ``plans`` records as a pyarrow Table, the columns of the DataFrame
        without importing pandas (what write_mission writes; a DataFrame once built is used)."""
        rows, columns = self._rows[name]
        if name in self.__dict__ or not isinstance(rows, list) or not rows:
            import pyarrow as pa

            return pa.Table.from_pandas(getattr(self, name), preserve_index=False)
        extra: dict[str, np.ndarray] = {}
        if name == "steps":  # a state model's columns, then the observers' tick columns
            if self._step_extras is not None:
                names, values = self._step_extras
                grid = np.array(values, dtype=float).reshape(len(values), len(names))
                extra.update({n: grid[:, k] for k, n in enumerate(names)})
            extra.update({n: np.asarray(v, dtype=float) for n, v in self._tick_columns.items()})
        return _arrow(rows, columns, extra)

    def plot(self, fig: Any = None) -> Any:
        """The mission's four panels (path on the map, fault, load, speed): a matplotlib
        Figure that pyplot does not own (shown in a notebook as it is returned), or drawn into
        ``fig`` (a Figure or SubFigure)."""
        return presenters.present("mission_figure", self, fig=fig)

    def plot_path(self, ax: Any = None, **style: Any) -> Any:
        """The path over the true terrain map with the observation windows, on ``ax`` or on a
        new figure; ``style`` goes to the path's line.  Returns the Axes."""
        return presenters.present("path_axes", self, ax=ax, **style)

    def plot_fault(self, ax: Any = None, **style: Any) -> Any:
        """The fault estimate (mean, 95% band) and the truth against time, on ``ax`` or on a
        new figure; ``style`` goes to the estimate's line.  Returns the Axes."""
        return presenters.present("fault_axes", self, ax=ax, **style)

    def plot_prognosis(self, fig: Any = None) -> Any:
        """The prognosis view: predicted end-of-mission fault and RUL at every replan against
        the truth and the critical fault (a matplotlib Figure, or drawn into ``fig``)."""
        return presenters.present("prognosis_figure", self, fig=fig)

    def plot_calibration(self, fig: Any = None) -> Any:
        """The calibration over the mission: the PIT of the true end fault and the share of
        replans covered by FVaR, the sharpness, and at an end of life the predicted RUL in the
        alpha-lambda cone (a matplotlib Figure, or drawn into ``fig``)."""
        return presenters.present("calibration_figure", self, fig=fig)

    def save(self, directory: str | Path, figures: bool = True) -> Any:
        """Write summary.json, steps.parquet and plans.parquet into ``directory`` (and, with
        ``figures``, the report: figures/ and index.html); returns the folder."""
        return presenters.present("save_mission", self, directory, figures)

    def _repr_html_(self) -> str:
        return presenters.present("mission_html", self)

    def __repr__(self) -> str:
        s = self.summary
        return (f"MissionResult(name={s.get('name')!r}, seed={s.get('seed')}, "
                f"outcome={s.get('outcome')!r}, replans={s.get('replans')})")


def build_fault_model(scenario: Scenario) -> Any:
    """The fault model the scenario names; PluginError when it breaks the contract (no
    ``floor``).  Building one has no side effects, so a campaign checks it before its runs."""
    fault_model = plugins.registry().get("fault_model", scenario.fault.model)(scenario.fault)
    if not hasattr(fault_model, "floor"):
        raise PluginError(f"fault model {scenario.fault.model!r} has no attribute 'floor' (the "
                          "least value its fault can take: 0 for a crack, -inf for none; "
                          "see docs/plugins.md)")
    return fault_model


def build_truth_model(scenario: Scenario) -> Any:
    """The fault model of the ground truth: a second instance of the scenario's model built
    from ``[truth]``'s parameters (:meth:`Scenario.truth_fault`); None without ``[truth]`` (the
    truth is then the planner's and the prognoser's model itself)."""
    if not scenario.truth.values:
        return None
    return plugins.registry().get("fault_model", scenario.fault.model)(scenario.truth_fault())


def build_components(scenario: Scenario) -> tuple[Any, Any, Any, Any]:
    """The fault model, prognoser, terrain estimator and cost function the scenario names."""
    reg = plugins.registry()
    fault_model = build_fault_model(scenario)
    prognoser = reg.get("prognoser", scenario.prognosis.method)(fault_model, scenario)
    estimator = reg.get("terrain_estimator", scenario.estimator.method)(scenario.estimator)
    if implements(estimator, UsesTerrainValues):
        estimator.bind_terrain_values(tuple(scenario.map.terrain_values))
    cost_fn = reg.get("cost_function", scenario.cost.method)(scenario.cost)
    return fault_model, prognoser, estimator, cost_fn


def run_mission(scenario: Scenario, seed: int | None = None, grid: Grid | None = None,
                field: str = "auto") -> MissionResult:
    """Simulate one mission of a validated scenario; ``seed`` overrides the scenario's noise seed.

    ``field`` picks how the cost-to-go is computed: "incremental" (D* Lite repair), "dijkstra"
    (from scratch at every replan) or "auto" (by map size); all give identical missions.
    """
    # a hook's SystemExit or KeyboardInterrupt is that plugin's error; limits.run_seconds
    with plugin_code():
        # what the scenario's missions share (the conformal calibration, once per process) is
        # not this mission's work: outside its time limit and its wall time
        table = prepare_scenario(scenario, run_mission)  # the conformal calibration's
        with time_limit(scenario.limits.run_seconds):
            return _run_mission(scenario, seed, grid, field, table)


def _run_mission(scenario: Scenario, seed: int | None, grid: Grid | None,
                 field: str, table: CalibrationTable | None) -> MissionResult:
    wall0 = time.perf_counter()
    seed = scenario.seed if seed is None else int(seed)
    grid = grid_for(scenario) if grid is None else grid
    fault_model, prognoser, estimator, cost_fn = build_components(scenario)
    # children 0 and 1 drive the truth and the measurements; 2 any prognoser that samples; 3
    # the draws of unseen terrain (prognosis.unseen_terrain = "sampled")
    rng_truth, rng_meas, rng_prog, rng_terrain = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4))
    if implements(prognoser, SeededPrognoser):
        prognoser.seed(rng_prog)
    observers = MissionObservers(plugins.registry(), scenario.observers.use)

    env = simpy.Environment()
    done = env.event()
    belief = Belief(grid, estimator)
    truth_model = build_truth_model(scenario)
    vehicle = Vehicle(env, grid, scenario.vehicle.start, truth_model)
    sensor = Sensor(env, belief, scenario.vehicle.sensor_range)
    # a model given as its equations (several states, outputs) has the state monitor
    monitor = StateMonitor if has_states(fault_model) else HealthMonitor
    health = monitor(env, vehicle, fault_model, prognoser, scenario.health,
                     scenario.limits.max_steps, rng_truth, rng_meas, done, truth_model)
    planner = Planner(grid, scenario, fault_model, prognoser, cost_fn, field=field,
                      **planner_arguments(scenario, rng_terrain, table))
    navigator = Navigator(env, vehicle, sensor, health, planner, fault_model,
                          scenario.vehicle.goal, done)
    mission = None
    if observers:
        mission = MissionContext(scenario, seed, grid, belief, fault_model, prognoser, estimator,
                                 cost_fn, env, vehicle, health, navigator)
        observers.attach(mission, health, navigator)
    env.run(until=done)
    outcome = str(done.value)

    end_time = health.arrival if outcome == "goal_reached" and health.arrival is not None else env.now
    last = health.rows[-1]
    length, terrain, damage = vehicle.driven(env.now)
    end = scenario.vehicle.goal if outcome == "goal_reached" else vehicle.state_at(env.now)[:2]
    plans, plan_columns = _calibrated(navigator, outcome, last.fault_true, float(end_time),
                                      float(fault_model.critical))
    summary = {
        "name": scenario.name,
        "seed": seed,
        "outcome": outcome,
        "path_length": length,
        "mission_time": float(end_time),
        "travel_steps": health.ticks,
        "terrain_cost": terrain,
        "damage": damage,
        "fault_eom_mean": last.fault_mean,
        "fault_eom_var": last.fault_var,
        "fault_eom_true": last.fault_true,
        "replans": len(navigator.plans),
        "infeasible_replans": navigator.infeasible,
        "accomplished": accomplished(grid, scenario.vehicle.start, scenario.vehicle.goal, end),
        **calibration.mission_calibration(plan_columns, last.fault_true, outcome),
        "map_draws": grid.draws,
        "wall_time_s": time.perf_counter() - wall0,
        # the scenario this mission ran, its noise seed included: running it again repeats it
        "config": (scenario if seed == scenario.seed
                   else dataclasses.replace(scenario, seed=seed)).to_dict(),
    }
    columns = observers.finished(mission, summary) if observers else {}
    if columns:
        config = summary.pop("config")  # the resolved scenario stays the last entry
        summary.update(columns)
        summary["config"] = config
    extras = ((health.extra_columns, health.extra_rows) if isinstance(health, StateMonitor)
              else None)
    return MissionResult(summary=summary, steps=health.rows, plans=plans, grid=grid,
                         observed=belief.observed.copy(),
                         replan_timing=np.asarray(planner.timing, dtype=float).reshape(-1, 2),
                         step_extras=extras, tick_columns=observers.tick_columns())


def _calibrated(navigator: Navigator, outcome: str, truth: float, end_time: float,
                critical: float) -> tuple[list[PlanRow], dict[str, np.ndarray]]:
    """The navigator's plan rows with their calibration against the mission's end
    (:func:`missionsim.health.calibration.replan_calibration`), and the columns the summary's
    calibration reads."""
    rows = navigator.plans
    if not rows:
        return rows, {name: np.empty(0) for name in _CALIBRATION_INPUTS + REPLAN_FIELDS}
    columns = dict(zip(_CALIBRATION_INPUTS, map(np.array, zip(*map(_inputs_of, rows)))))
    fields = calibration.replan_calibration(columns, navigator.plan_samples, outcome, truth,
                                            end_time, critical)
    columns.update(fields)
    by_row = zip(*(fields[name].tolist() for name in REPLAN_FIELDS))
    return [row.calibrated(f) for row, f in zip(rows, by_row)], columns


#: the plan row fields the calibration reads
_CALIBRATION_INPUTS = ("t", "plan_fvar", "plan_fault_mean", "plan_fault_var", "plan_rul",
                       "plan_rul_censored")
_inputs_of = operator.itemgetter(*(PLAN_COLUMNS.index(c) for c in _CALIBRATION_INPUTS))


def _frame(rows: pd.DataFrame | list, columns: list[str]) -> pd.DataFrame:
    """The DataFrame of a list of records, built column by column (the dtypes of
    ``DataFrame.from_records``, at a fraction of its cost); a DataFrame as it is."""
    if not isinstance(rows, list):
        return rows
    import pandas as pd  # on demand: a run that only writes its files never imports pandas

    if not rows:
        return pd.DataFrame.from_records(rows, columns=columns)
    return pd.DataFrame({name: np.array(col) for name, col in zip(columns, zip(*rows))},
                        columns=columns)


def _arrow(rows: list, columns: list[str], extra: dict[str, np.ndarray] | None = None
           ) -> pa.Table:
    """The pyarrow Table of a non-empty list of records, column by column through the numpy
    arrays :func:`_frame` makes (so the same column types as the DataFrame's parquet file),
    with the ``extra`` columns last."""
    from missionsim.outputs import arrow_table

    return arrow_table({**{name: np.array(col) for name, col in zip(columns, zip(*rows))},
                        **(extra or {})})

