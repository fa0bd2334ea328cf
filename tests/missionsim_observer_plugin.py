"""An observer plugin for the campaign test, loaded in every process through MISSIONSIM_PLUGINS:
adds the summary columns ``top_speed`` and ``replans_seen``."""

from __future__ import annotations

from missionsim.hookspecs import hookimpl


@hookimpl
def missionsim_tick(mission, tick):
    mission.store["top"] = max(mission.store.get("top", 0.0), tick.speed)


@hookimpl
def missionsim_replanned(mission, plan):
    mission.store["replans"] = mission.store.get("replans", 0) + 1


@hookimpl
def missionsim_mission_finished(mission, summary):
    return {"top_speed": mission.store["top"], "replans_seen": mission.store["replans"]}
