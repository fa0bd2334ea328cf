"""Observer plugins for calibration studies: :class:`FirstReplanObserver`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from missionsim.hookspecs import hookimpl

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.kernel.mission import MissionContext, Replan


class FirstReplanObserver:
    """An observer plugin for calibration studies: the FVaR that the prognoser, as it was at the
    first replan, predicts along the load profile the vehicle then actually drove.

    Adds the summary columns ``first_fvar_executed`` and ``first_executed_ticks``.  Compare
    with ``fault_eom_true``: over many missions the fraction at or below should be ``risk``.
    (Row 0 of plans.parquet, ``plan_fvar``, is the prediction for the *planned* profile, which the
    receding horizon then revises.)
    """

    @hookimpl
    def missionsim_mission_started(self, mission: MissionContext) -> None:
        mission.store["first_replan"] = {"snapshot": None, "drives": []}

    @hookimpl
    def missionsim_replanned(self, mission: MissionContext, plan: Replan) -> None:
        import copy

        if plan.number == 0:
            mission.store["first_replan"]["snapshot"] = copy.deepcopy(mission.prognoser)

    @hookimpl
    def missionsim_tick(self, mission: MissionContext, tick: Any) -> None:  # a Tick
        state = mission.store["first_replan"]
        if state["snapshot"] is not None and tick.number >= 1:
            state["drives"].append(tick.drive)

    @hookimpl
    def missionsim_mission_finished(self, mission: MissionContext,
                                    summary: dict[str, Any]) -> dict[str, Any]:
        state = mission.store["first_replan"]
        drives = np.array(state["drives"])
        if state["snapshot"] is None or drives.size == 0:
            return {"first_fvar_executed": None, "first_executed_ticks": 0}
        pred = state["snapshot"].predict(drives[None, :], np.array([drives.size]))
        return {"first_fvar_executed": float(pred.fvar[0]),
                "first_executed_ticks": int(drives.size)}
