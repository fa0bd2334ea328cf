"""Results in a notebook: a mission's or a campaign's summary table and figure as HTML, the
figure as a matplotlib Figure, and the result's files written to a folder.

:class:`~missionsim.kernel.mission.MissionResult` (``run_mission``) and :class:`CampaignResult`
(``missionsim.load(DIR)`` of a campaign folder) delegate ``_repr_html_``, ``plot()`` and
``save(dir)`` here, so that importing missionsim does not import matplotlib.
"""

from __future__ import annotations

import html
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from missionsim.errors import MissionsimError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from missionsim.kernel.mission import MissionResult


def figure_html(fig: Figure) -> str:
    """A matplotlib Figure as an inline PNG <img> (:func:`missionsim.report.canvas.figure_html`,
    imported on use: it imports matplotlib)."""
    from missionsim.report.canvas import figure_html as html_of

    return html_of(fig)


def summary_html(summary: dict) -> str:
    """The summary as a table of (summary, value, unit) at full precision
    (:func:`missionsim.report.html.summary_table`)."""
    from missionsim.report.html import summary_table

    rows = "".join(f"<tr><th style='text-align: left'>{html.escape(k)}</th>"
                   f"<td>{html.escape(v)}</td><td>{html.escape(u)}</td></tr>"
                   for k, v, u in summary_table(summary).itertuples(index=False))
    return f"<table><tr><th>summary</th><th>value</th><th>unit</th></tr>{rows}</table>"


# ---- missions ----------------------------------------------------------------------------------

def mission_figure(result: MissionResult, fig: Any = None) -> Figure:
    """The mission's four panels (:func:`missionsim.report.figures.draw_mission`)."""
    from missionsim.report.figures import draw_mission

    return draw_mission(result.summary, result.steps, result.plans, result.grid, fig=fig)


def path_axes(result: MissionResult, ax: Any = None, **style: Any) -> Axes:
    """The path on the map (:func:`missionsim.report.figures.plot_path`)."""
    from missionsim.report.figures import plot_path

    return plot_path(result.summary, result.steps, result.plans, result.grid, ax=ax, **style)


def fault_axes(result: MissionResult, ax: Any = None, **style: Any) -> Axes:
    """The fault against time (:func:`missionsim.report.figures.plot_fault`)."""
    from missionsim.report.figures import plot_fault

    return plot_fault(result.summary, result.steps, ax=ax, **style)


def prognosis_figure(result: MissionResult, fig: Any = None) -> Figure:
    """The prognosis view (:func:`missionsim.report.prognosis.draw_prognosis`)."""
    from missionsim.report.prognosis import draw_prognosis

    return draw_prognosis(result.summary, result.steps, result.plans, fig=fig)


def calibration_figure(result: MissionResult, fig: Any = None) -> Figure:
    """The calibration over the mission
    (:func:`missionsim.report.calibration.draw_mission_calibration`)."""
    from missionsim.report.calibration import draw_mission_calibration

    return draw_mission_calibration(result.summary, result.plans, fig=fig)


def mission_html(result: MissionResult) -> str:
    title = html.escape(f"mission {result.summary.get('name')} (seed {result.summary.get('seed')})")
    return (f"<div><h3>{title}</h3><div style='display: flex; gap: 1em; align-items: "
            f"flex-start'>{summary_html(result.summary)}<div style='flex: 1'>"
            f"{figure_html(mission_figure(result))}"
            f"{figure_html(prognosis_figure(result)) if len(result.plans) else ''}"
            f"</div></div></div>")


def save_mission(result: MissionResult, directory: str | Path, figures: bool = True) -> Path:
    """summary.json, steps.parquet, plans.parquet (and the report's figures and index.html)."""
    from missionsim.mission_files import write_mission
    from missionsim.outputs import mission_folder
    from missionsim.report import make_report

    with mission_folder(directory, "MissionResult.save") as out:  # never another's files
        write_mission(result, out)
    if figures:
        make_report(out)
    return out


# ---- campaigns ---------------------------------------------------------------------------------

@dataclass
class CampaignResult:
    """A campaign folder read back: its runs (runs.parquet), per-group summary, manifest."""

    out: Path
    runs: pd.DataFrame
    manifest: dict

    @property
    def group_keys(self) -> list[str]:
        return list(self.manifest.get("group_keys", ["case"]))

    @property
    def summary(self) -> pd.DataFrame:
        """Per case and sweep point: rates, means and 95% intervals (summary.csv)."""
        from missionsim.campaign.summary import summarize

        return summarize(self.runs, self.group_keys, self.manifest.get("override_keys", []))

    def plot(self, fig: Any = None) -> Figure:
        """The overview figure: distributions per case and the success rate (a Figure that
        pyplot does not own, or drawn into ``fig``, a Figure or SubFigure)."""
        from missionsim.report.figures import draw_campaign

        return draw_campaign(self.runs, self.group_keys, self.title, fig=fig)

    def plot_metric(self, metric: str, ax: Any = None, **style: Any) -> Axes:
        """The distribution of one metric per case (``"success_rate"``: the success rate), on
        ``ax`` or on a new figure; ``style`` goes to the runs' dots.  Returns the Axes."""
        from missionsim.report.figures import plot_metric

        return plot_metric(self.runs, metric, self.group_keys, ax=ax, **style)

    @property
    def title(self) -> str:
        return f"campaign {self.manifest.get('name', self.out.name)}"

    def save(self, directory: str | Path) -> Path:
        """runs.parquet, summary.csv and the report (figures, index.html) in ``directory``."""
        from missionsim.outputs import atomic_write_parquet, atomic_write_text, check_output_folder
        from missionsim.report import make_report

        out = Path(directory)
        check_output_folder(out, ("campaign",), "CampaignResult.save")
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_parquet(self.runs, out / "runs.parquet")
        atomic_write_text(out / "summary.csv", self.summary.to_csv(index=False))
        atomic_write_text(out / "campaign.json", json.dumps(self.manifest, indent=2,
                                                            default=str) + "\n")
        make_report(out)
        return out

    def _repr_html_(self) -> str:
        from missionsim.report import compact_summary

        table = compact_summary(self.summary, self.group_keys).to_html(index=False, border=0)
        return (f"<div><h3>{html.escape(self.title)}: {len(self.runs)} runs</h3>{table}"
                f"{figure_html(self.plot())}</div>")

    def __repr__(self) -> str:
        return f"CampaignResult({str(self.out)!r}, runs={len(self.runs)})"


def load(directory: str | os.PathLike) -> Any:
    """A mission folder as a MissionResult, a campaign folder as a :class:`CampaignResult`, a
    comparison's folder as its :class:`~missionsim.report.compare.Comparison` (the folders it
    names, compared again)."""
    from missionsim.kernel.mission import MissionResult
    from missionsim.report.figures import grid_of

    out = Path(directory)
    if (out / "campaign.json").is_file():
        from missionsim.report.compare import _campaign_runs

        runs, manifest = _campaign_runs(out)
        return CampaignResult(out, runs, manifest)
    if (out / "compare.json").is_file():
        from missionsim.report.compare import load_comparison

        return load_comparison(out)
    if (out / "summary.json").is_file():
        from missionsim.mission_files import read_mission

        summary, steps, plans = read_mission(out)
        summary.pop("provenance", None)
        grid = grid_of(summary["config"])
        return MissionResult(summary=summary, steps=steps, plans=plans, grid=grid,
                             observed=None)
    raise MissionsimError(f"{out}: not a mission folder (summary.json), a campaign folder "
                          "(campaign.json) or a comparison's (compare.json)")
