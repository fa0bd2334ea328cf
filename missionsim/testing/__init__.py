"""Contract tests for missionsim plugin authors; also a pytest plugin (entry point ``pytest11``).

The kit, by concern: :mod:`~missionsim.testing.common` (the paper's loads, components built the
way the engine does, the Monte Carlo oracle), :mod:`~missionsim.testing.faults`,
:mod:`~missionsim.testing.prognosers`, :mod:`~missionsim.testing.components` (cost functions and
terrain estimators), :mod:`~missionsim.testing.observers` and :mod:`~missionsim.testing.fixtures`.

Call the checks from your own tests with your component::

    from missionsim.testing import check_fault_model, check_health_model, check_prognoser

    def test_my_fault_model_keeps_the_contract():
        check_fault_model(MyLaw)

    def test_my_several_state_model_keeps_the_contract():
        check_health_model(MyBattery)

    def test_my_prognoser_matches_monte_carlo():
        check_prognoser(MyPrognoser)

Each check raises ``AssertionError`` with a message saying which rule broke.  The oracles are
independent of the component under test: a brute-force Monte Carlo of the fault model's own truth
transition (:func:`monte_carlo`) for prognosers, finite differences and dense grids for fault
models.  Installing missionsim also installs these fixtures into pytest
(:mod:`missionsim.testing.fixtures`, found through this package, the ``pytest11`` entry point):

- ``missionsim_use``: ``missionsim_use(plugin, ...)`` registers plugin objects (modules or
  instances with ``@hookimpl`` methods) for the rest of the test, as if they were installed;
- ``missionsim_small_scenario``: ``missionsim_small_scenario(**dotted)`` a validated, fast
  scenario (a 10 x 8 random map) with dotted overrides, e.g. ``{"fault.model": "mine"}``.
"""

from __future__ import annotations

from missionsim.testing.common import (
    PAPER_SPEEDS,
    PAPER_TERRAINS,
    REFERENCE_LOADS,
    _drives,  # noqa: F401  (the project's own tests use it)
    _with_defaults,  # noqa: F401
    fault_config,
    monte_carlo,
    paper_load,
    scenario_for,
)
from missionsim.testing.components import check_cost_function, check_terrain_estimator
from missionsim.testing.faults import check_fault_model
from missionsim.testing.fixtures import missionsim_small_scenario, missionsim_use
from missionsim.testing.health_models import check_health_model
from missionsim.testing.observers import FirstReplanObserver
from missionsim.testing.prognosers import check_prognoser

__all__ = ["PAPER_SPEEDS", "PAPER_TERRAINS", "REFERENCE_LOADS", "FirstReplanObserver",
           "check_cost_function", "check_fault_model", "check_health_model", "check_prognoser",
           "check_terrain_estimator", "fault_config", "missionsim_small_scenario",
           "missionsim_use", "monte_carlo", "paper_load", "scenario_for"]
