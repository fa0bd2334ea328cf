"""``missionsim report DIR``: figures and an index.html for a mission or a campaign folder."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from missionsim.errors import MissionsimError

FIGURES_DIR = "figures"


@dataclass
class Report:
    """What :func:`make_report` wrote."""

    index: Path
    figures: list[Path]


def make_report(directory: str | os.PathLike) -> Report:
    """Draw the figures of a mission folder (summary.json, steps.parquet, plans.parquet) or of a
    campaign folder (campaign.json, runs), into ``DIR/figures/`` with ``DIR/index.html``."""
    out = Path(directory)
    if (out / "campaign.json").is_file():
        return _campaign_report(out)
    if (out / "summary.json").is_file():
        return _mission_report(out)
    raise MissionsimError(f"{out}: not a mission folder (summary.json) or a campaign folder "
                          "(campaign.json)")


def _mission_report(out: Path) -> Report:
    from missionsim.report.figures import grid_of, mission_figure
    from missionsim.report.html import write_index

    try:
        summary = json.loads((out / "summary.json").read_text())
        steps = pd.read_parquet(out / "steps.parquet")
        plans = pd.read_parquet(out / "plans.parquet")
    except (OSError, ValueError) as e:
        raise MissionsimError(f"{out}: cannot read the mission files: {e}") from None
    figures = out / FIGURES_DIR
    figures.mkdir(exist_ok=True)
    path = mission_figure(summary, steps, plans, grid_of(summary["config"]),
                          figures / "mission.png")
    table = pd.DataFrame([(k, v) for k, v in summary.items() if k != "config"],
                         columns=["summary", "value"])
    index = write_index(out, f"mission {summary['name']}", [(path, "The mission: path over the "
                        "terrain map with the observation windows, fault estimate, load and "
                        "speed profiles")], table)
    return Report(index, [path])


def _campaign_report(out: Path) -> Report:
    from missionsim.campaign.store import (
        RUNS_TABLE,
        STEPS_DIR,
        read_manifest,
        read_records,
        runs_frame,
    )
    from missionsim.campaign.summary import summarize
    from missionsim.report.figures import campaign_figures, fault_trajectories
    from missionsim.report.html import write_index

    manifest = read_manifest(out)
    group_keys = manifest.get("group_keys", ["case"])
    if (out / RUNS_TABLE).is_file():
        runs = pd.read_parquet(out / RUNS_TABLE)
    else:  # an unfinished campaign: draw what is on disk
        runs = runs_frame(read_records(out), manifest.get("override_keys", []),
                          manifest.get("base", {}))
    if runs.empty:
        raise MissionsimError(f"{out}: the campaign has no finished runs yet")
    title = f"campaign {manifest.get('name', out.name)}"
    figures = out / FIGURES_DIR
    figures.mkdir(exist_ok=True)
    made = campaign_figures(runs, group_keys, title, figures)
    steps_dir = out / STEPS_DIR
    if steps_dir.is_dir() and any(steps_dir.glob("*.parquet")):
        steps = pd.read_parquet(steps_dir, columns=["run", "t", "fault_true"])
        made.append((fault_trajectories(steps, runs, group_keys, title,
                                        figures / "fault_trajectories.png"),
                     "True fault over time per case"))
    summary = summarize(runs, group_keys, manifest.get("override_keys", []))
    note = (f"{len(runs)} runs of {manifest.get('runs', len(runs))}; full tables: runs.parquet, "
            "summary.csv.")
    index = write_index(out, title, made, compact_summary(summary, group_keys), note)
    return Report(index, [p for p, _ in made])


#: The metrics of the report's summary table: (column, heading).
TABLE_METRICS = [("path_length", "path length"), ("travel_steps", "travel steps"),
                 ("mission_time", "mission time [s]"), ("terrain_cost", "terrain cost"),
                 ("fault_eom_true", "fault at end (true)")]


def compact_summary(summary: pd.DataFrame, group_keys: list[str]) -> pd.DataFrame:
    """One row per case: rates, and ``mean [95% interval]`` of the main metrics (as text)."""
    def cell(row, m: str) -> str:
        mean, low, high = row[f"{m}_mean"], row[f"{m}_ci95_low"], row[f"{m}_ci95_high"]
        if pd.isna(mean):
            return "–"
        return f"{mean:.4g}" if pd.isna(low) else f"{mean:.4g} [{low:.4g}, {high:.4g}]"

    rows = []
    for _, row in summary.iterrows():
        out = {k: row[k] for k in group_keys}
        out.update({"runs": row["runs"], "success": f"{100 * row['success_rate']:.1f}%",
                    "failed": row["failed"]})
        for m, heading in TABLE_METRICS:
            if f"{m}_mean" in summary:
                out[heading] = cell(row, m)
        rows.append(out)
    return pd.DataFrame(rows)
