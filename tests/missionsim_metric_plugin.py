"""A plugin for the metric tests, loaded in every process through MISSIONSIM_PLUGINS: the summary
column ``avg_speed`` (path length / mission time) and its declaration, higher is better."""

from __future__ import annotations

from missionsim.hookspecs import hookimpl


@hookimpl
def missionsim_register_metrics(register):
    register("avg_speed", label="average speed", unit="cells/s", direction="higher",
             format="{:.3f}")


@hookimpl
def missionsim_mission_finished(mission, summary):
    time = summary["mission_time"]
    return {"avg_speed": summary["path_length"] / time if time > 0 else None}
