"""pluggy hook specifications of missionsim (specs only).

Swappable components are *registration* hooks: each receives a ``register(name, factory)``
callable and calls it once per component it provides (a name registered twice is an error).  The
scenario then picks a component by name (``fault.model``, ``prognosis.method``,
``estimator.method``, ``cost.method``), so the winner never depends on install order.  Built-ins
register through these same hooks.  A factory may declare its own scenario keys in a ``params``
attribute (name -> :class:`missionsim.params.Param`); the scenario then accepts exactly those
keys in the component's section.  How to write a plugin: docs/plugins.md.

Observers are *list* hooks: every implementation is called, in pluggy's order, during each
mission (``missionsim_mission_started``, ``missionsim_tick``, ``missionsim_replanned``,
``missionsim_mission_finished``); the last may add scalar columns to the mission summary, and an
observer that declares ``tick_columns`` may add per-tick columns to its steps from
``missionsim_tick``.  A scenario chooses its observers by plugin name (``[observers] use``;
default: every registered one).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:  # pragma: no cover - the annotations name the contract, the ground floor
    from missionsim.contracts import MissionView, Replan, Tick

PROJECT = "missionsim"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

Register = Callable[[str, Any], None]


@hookspec
def missionsim_register_fault_models(register: Register) -> None:
    """Register fault models: ``register(name, factory)``.

    ``factory(config: FaultConfig) -> FaultModel`` (see :mod:`missionsim.contracts`).  Called
    once when the plugin manager is built.  The fault model gives the per-tick damage drive of a
    load history, its noisy truth transition, the EKF linearisation, and the additive damage
    proxy the cost-to-go field uses (docs/reference.md §2.5, §2.6).
    """


@hookspec
def missionsim_register_prognosers(register: Register) -> None:
    """Register prognosers: ``register(name, factory)``.

    ``factory(fault_model, config: Scenario) -> Prognoser`` (see :mod:`missionsim.contracts`).
    A prognoser estimates the fault online from one measurement per health tick and predicts,
    for a batch of candidate load profiles at once, FVaR at the end of the mission and the RUL.
    """


@hookspec
def missionsim_register_terrain_estimators(register: Register) -> None:
    """Register terrain estimators for unobserved cells: ``register(name, factory)``.

    ``factory(config: EstimatorConfig) -> TerrainEstimator``; the estimator's
    ``estimate(terrain, observed, obstacle)`` returns the belief value (a scalar or an (H, W)
    array) of the unobserved cells after every sensor sweep (docs/reference.md §2.3);
    ``terrain`` is the true map, to be read only where ``observed`` is True.
    """


@hookspec
def missionsim_register_cost_functions(register: Register) -> None:
    """Register cost functions: ``register(name, factory)``.

    ``factory(config: CostConfig) -> CostFunction`` (see :mod:`missionsim.planning.costs`).  A cost
    function gives the cost-to-go edge weights (docs/reference.md §2.6), decides which scored
    (node, speed) pairs are feasible, and combines travel time, terrain and prognosis into the
    cost J (docs/reference.md §2.4).
    """


# ---- observers (list hooks) -------------------------------------------------------------------

@hookspec
def missionsim_mission_started(mission: MissionView) -> None:
    """A mission is about to run.

    ``mission`` (:class:`missionsim.contracts.MissionView`) holds the scenario, the noise
    seed, the grid, the belief and the components (``fault_model``, ``prognoser``, ``estimator``,
    ``cost_fn``); ``mission.store`` is a dict for an observer's own per-mission state.  Called
    once, after the components are built and before the first health tick.  Returns nothing.
    """


@hookspec
def missionsim_tick(mission: MissionView, tick: Tick) -> dict[str, float] | None:
    """A health tick was recorded (also the measurement at t = 0, before the first replan).

    ``tick`` (:class:`missionsim.contracts.Tick`) holds the row of ``steps.parquet``
    (``t, x, y, speed, terrain, load, fault_true, measurement, fault_mean, fault_var``) plus
    ``number`` (ticks since the start) and ``drive`` (the fault model's drive of the tick).  Called
    once per tick, after the estimator's update.  Returns None; or, from a plugin that declares
    ``tick_columns`` (a list of names, or a mapping name -> meaning), a dict of numbers (or None)
    for some or all of them: each is a float column of the mission's steps (steps.parquet, a
    campaign's steps dataset), NaN where not given.  A tick column that repeats a steps column,
    ``run``, ``case``, ``replication`` or another plugin's, an undeclared key, a value that is
    not a number, or a value returned without ``tick_columns``, is a
    :class:`missionsim.errors.PluginError`.  Only missions with at least one implementation pay
    for building ``tick``.
    """


@hookspec
def missionsim_replanned(mission: MissionView, plan: Replan) -> None:
    """The planner decided, at a replanning point.

    ``plan`` (:class:`missionsim.contracts.Replan`) holds ``number`` (the row of
    ``plans.parquet``), ``t``, ``position`` and ``decision`` (a
    :class:`missionsim.planning.step.Decision`: target, speed, plan_fvar, plan_rul, ...).  Called
    after each successful replan, before the vehicle drives.  Returns nothing.
    """


@hookspec
def missionsim_mission_finished(mission: MissionView,
                                summary: dict[str, Any]) -> dict[str, Any] | None:
    """The mission ended; ``summary`` is its summary (docs/reference.md, Output files) so far, to
    read, not to change.

    Return a dict of extra scalar columns (str, int, float, bool or None values) or None.  Every
    implementation's columns are merged into the summary, and so into ``summary.json`` and a
    campaign's rows; a column that repeats a built-in summary key or another observer's column,
    or takes a name a campaign's runs table reserves (``run``, ``case``, ``replication``,
    ``status``, ``error``, ``config``, a dotted name), is a
    :class:`missionsim.errors.PluginError`, raised as the mission receives it.
    """
