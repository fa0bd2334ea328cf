"""The component kinds: one table, from which the plugin manager's and the scenario's views
are derived (:data:`missionsim.plugins.KINDS`, :data:`missionsim.config.PLUGIN_KEYS`).

Each kind is registered through one hook and picked by one scenario key (its section's
``model`` or ``method``).  This module imports nothing of missionsim.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["KIND_TABLE", "Kind", "by_section"]


@dataclass(frozen=True)
class Kind:
    """A component kind: its name, the hook that registers it, and the key that picks one."""

    name: str     # e.g. "fault_model"
    hook: str     # the registration hook, e.g. "missionsim_register_fault_models"
    section: str  # the scenario section of the component, e.g. "fault"
    key: str      # the key of the section that names the component, e.g. "model"
    words: str    # the kind in words, for messages, e.g. "fault model"

    @property
    def dotted(self) -> str:
        """The dotted scenario key that picks a component, e.g. ``fault.model``."""
        return f"{self.section}.{self.key}"


#: Every component kind, in the order the hooks are called and the scenario is checked.
KIND_TABLE: tuple[Kind, ...] = (
    Kind("fault_model", "missionsim_register_fault_models", "fault", "model", "fault model"),
    Kind("prognoser", "missionsim_register_prognosers", "prognosis", "method", "prognoser"),
    Kind("terrain_estimator", "missionsim_register_terrain_estimators", "estimator", "method",
         "terrain estimator"),
    Kind("cost_function", "missionsim_register_cost_functions", "cost", "method",
         "cost function"),
)


def by_section() -> dict[str, Kind]:
    """Section name -> the kind whose component the section configures."""
    return {k.section: k for k in KIND_TABLE}
