"""pluggy hook specifications of missionsim (specs only).

Swappable components are *registration* hooks: each receives a ``register(name, factory)``
callable and calls it once per component it provides.  The scenario then picks a component by
name (``fault.model``, ``prognosis.method``, ``estimator.method``, ``cost.method``), so the winner
never depends on install order.  Built-ins register through these same hooks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pluggy

PROJECT = "missionsim"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

Register = Callable[[str, Any], None]


@hookspec
def missionsim_register_fault_models(register: Register) -> None:
    """Register fault models: ``register(name, factory)``.

    ``factory(config: FaultConfig) -> FaultModel`` (see :mod:`missionsim.health.base`).  Called
    once when the plugin manager is built.  The fault model gives the per-tick damage drive of a
    load history, its noisy truth transition, the EKF linearisation, and the additive damage
    proxy the cost-to-go field uses (SPEC 2.5, 2.6).
    """


@hookspec
def missionsim_register_prognosers(register: Register) -> None:
    """Register prognosers: ``register(name, factory)``.

    ``factory(fault_model, config: Scenario) -> Prognoser`` (see :mod:`missionsim.health.base`).
    A prognoser estimates the fault online from one measurement per health tick and predicts,
    for a batch of candidate load profiles at once, FVaR at the end of the mission and the RUL.
    """


@hookspec
def missionsim_register_terrain_estimators(register: Register) -> None:
    """Register terrain estimators for unobserved cells: ``register(name, factory)``.

    ``factory(config: EstimatorConfig) -> TerrainEstimator``; the estimator's
    ``estimate(terrain, observed, obstacle)`` returns the belief value (a scalar or an (H, W)
    array) of the unobserved cells after every sensor sweep (SPEC 2.3); ``terrain`` is the true
    map, to be read only where ``observed`` is True.
    """


@hookspec
def missionsim_register_cost_functions(register: Register) -> None:
    """Register cost functions: ``register(name, factory)``.

    ``factory(config: CostConfig) -> CostFunction`` (see :mod:`missionsim.planning.costs`).  A cost
    function gives the cost-to-go edge weights (SPEC 2.6), decides which scored (node, speed) pairs
    are feasible, and combines travel time, terrain and prognosis into the cost J (SPEC 2.4).
    """
