"""``missionsim compare DIR DIR... [--out DIR]``: missions overlaid on one map, or campaigns
side by side.

Mission folders: their paths on the map (one panel per distinct map; the paper's Figures 14-17
overlay the four weight sets on one), their true and estimated fault, load and speed against
time, and their summaries in one table.  Campaign folders: every case of every campaign in the
distribution figures, and, for every case that two campaigns share, the runs paired on the
same replication *where they drove the same map with the same noise seed* (a campaign with the
same master seed and maps, under common random numbers): mean differences and win rates against
the first campaign, with intervals over the maps (:mod:`missionsim.report.paired`).
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from missionsim import plugins
from missionsim.errors import MissionsimError
from missionsim.report.settings import (
    SETTINGS_CSV,
    campaign_settings,
    mission_settings,
    settings_diff,
)

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.report import Report



def _kind(folder: Path) -> str:
    if (folder / "campaign.json").is_file():
        return "campaign"
    if (folder / "summary.json").is_file():
        return "mission"
    raise MissionsimError(f"{folder}: not a mission folder (summary.json) or a campaign folder "
                          "(campaign.json)")


def _labels(dirs: Sequence[Path]) -> list[str]:
    """Short, distinct names for the folders: their own names, the parents' where they clash."""
    names = [d.name or str(d) for d in dirs]
    if len(set(names)) < len(names):
        names = [f"{d.parent.name}/{d.name}" for d in dirs]
    if len(set(names)) < len(names):
        names = [f"{i + 1}:{n}" for i, n in enumerate(names)]
    return names


@dataclass
class Comparison:
    """Folders compared (:func:`compare`): what differs in their settings, the summaries side
    by side and, for campaigns, every shared case paired on the same map and noise seed."""

    kind: str  # "mission" or "campaign"
    folders: list[Path]
    labels: list[str]
    #: one row per setting that differs: ``setting`` and one column per folder
    settings: pd.DataFrame
    #: missions: one row per mission; campaigns: one row per campaign and case
    summary: pd.DataFrame
    #: campaigns: :func:`paired_across` (empty when they share no map and noise seed)
    paired: pd.DataFrame
    note: str
    loaded: list = field(default_factory=list, repr=False)
    runs: pd.DataFrame | None = field(default=None, repr=False)
    group_keys: list[str] = field(default_factory=lambda: ["case"])
    point_keys: list[str] = field(default_factory=list)
    metrics: list[str] = field(default_factory=list)

    @property
    def colours(self) -> dict[str, Any]:
        """A colour per group label, the same for a case in every campaign
        (:func:`case_colour_map`)."""
        return {} if self.runs is None else case_colour_map(self.runs, self.group_keys)

    def plot(self, fig: Any = None) -> Any:
        """Missions: their paths, fault, load and speed overlaid; campaigns: the overview of
        every campaign's cases, a case in one colour in all of them.  A Figure that pyplot
        does not own, or drawn into ``fig``."""
        from missionsim.report.figures import draw_campaign, draw_missions

        if self.kind == "mission":
            return draw_missions(self.loaded, fig=fig)
        assert self.runs is not None
        return draw_campaign(self.runs, self.group_keys, "compare", fig=fig,
                             colours=self.colours)

    def save(self, out: str | os.PathLike) -> Report:
        """Write figures/, index.html, settings.csv, paired.csv (campaigns that pair) and
        compare.json into ``out`` (a folder that is new, empty or a comparison's)."""
        return _save(self, Path(out))

    def _repr_html_(self) -> str:
        from missionsim.report.canvas import figure_html

        parts = [f"<div><h3>{html.escape('compare ' + ', '.join(self.labels))}</h3>"
                 f"<p>{html.escape(self.note)}</p>"]
        if not self.settings.empty:
            parts.append("<h4>What differs</h4>" + self.settings.to_html(index=False, border=0))
        if not self.paired.empty:
            parts.append("<h4>Paired differences</h4>"
                         + paired_text(self.paired).to_html(index=False, border=0))
        parts.append(figure_html(self.plot()) + "</div>")
        return "".join(parts)

    def __repr__(self) -> str:
        return (f"Comparison({self.kind}s {', '.join(self.labels)}: {len(self.settings)} "
                f"settings differ, {len(self.paired)} paired rows)")


def compare(dirs: Sequence[str | os.PathLike], out: str | os.PathLike | None = None
            ) -> Comparison:
    """Compare mission folders or campaign folders: a :class:`Comparison` (``settings``: what
    differs, ``summary``, ``paired``, ``plot()``), also written to ``out`` when given."""
    folders = [Path(d) for d in dirs]
    if len(folders) < 2:
        raise MissionsimError("compare: give at least two mission or campaign folders")
    kinds = {_kind(f) for f in folders}
    if len(kinds) > 1:
        raise MissionsimError("compare: give mission folders or campaign folders, not both")
    if out is not None:  # before any work: a folder it may not write is refused at once
        from missionsim.outputs import check_output_folder

        check_output_folder(Path(out), ("compare",), "missionsim compare")
    labels = _labels(folders)
    if kinds == {"mission"}:
        comparison = _missions(folders, labels)
    else:
        comparison = _campaigns(folders, labels)
    if out is not None:
        comparison.save(out)
    return comparison


def _save(c: Comparison, out: Path) -> Report:
    from missionsim.outputs import (
        COMPARE_MANIFEST,
        atomic_save_figure,
        atomic_write_text,
        check_output_folder,
    )
    from missionsim.report import Report
    from missionsim.report.html import write_index

    check_output_folder(out, ("compare",), "missionsim compare")
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    if c.kind == "mission":
        path = figures / "missions.png"
        atomic_save_figure(c.plot(), path)
        made = [(path, "The missions: paths on the map, fault, load and speed against time")]
    else:
        made = _campaign_figures(c, out, figures)
    atomic_write_text(out / SETTINGS_CSV, c.settings.to_csv(index=False))
    atomic_write_text(out / COMPARE_MANIFEST, json.dumps(
        {"kind": "compare", "folders": [str(f.absolute()) for f in c.folders],
         "labels": c.labels}, indent=2) + "\n")
    index = write_index(out, "compare " + ", ".join(c.labels), made, c.summary, c.note,
                        settings=c.settings, settings_title="What differs")
    return Report(index, [p for p, _ in made])


def load_comparison(out: Path) -> Comparison:
    """A comparison folder read back: the folders its compare.json names, compared again."""
    try:
        data = json.loads((out / "compare.json").read_text(encoding="utf-8"))
        folders = [Path(f) for f in data["folders"]]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise MissionsimError(f"{out / 'compare.json'}: not a comparison's manifest "
                              f"({type(e).__name__})") from None
    for f in folders:
        if not ((f / "campaign.json").is_file() or (f / "summary.json").is_file()):
            raise MissionsimError(f"{out / 'compare.json'}: names {f}, which is no longer a "
                                  "mission or a campaign folder; compare the folders again")
    return compare(folders)


# ---- the terminal's and the page's tables -------------------------------------------------------

def metric_label(metric: str) -> str:
    """How a metric is named in the comparison's tables and figures (one place, so that a
    metric's declaration can replace it)."""
    from missionsim.report.comparisons import label

    return label(metric)


def paired_text(paired: pd.DataFrame) -> pd.DataFrame:
    """The paired differences as text: one row per compared case, campaign and metric with the
    mean difference, the win rate and their 95% intervals."""
    def g(v: float) -> str:
        return "–" if pd.isna(v) else f"{v:.4g}"

    rows: list[dict[str, Any]] = []
    for d in paired.to_dict("records"):
        rows.append({"case": d["compared case"], "campaign": d["case"],
                     "against": d["baseline"], "metric": metric_label(d["metric"]),
                     "pairs": int(d["pairs"]),
                     "mean difference [95% CI]": f"{g(d['mean_diff'])} [{g(d['diff_ci95_low'])}, "
                                                 f"{g(d['diff_ci95_high'])}]",
                     "lower in [95% CI]": "–" if pd.isna(d["win_rate"]) else
                     f"{100 * d['win_rate']:.0f}% [{100 * d['win_ci95_low']:.0f}, "
                     f"{100 * d['win_ci95_high']:.0f}]"})
        for k in paired.columns[:paired.columns.get_loc("compared case")]:
            rows[-1][k] = d.get(k)
    return pd.DataFrame(rows)


def rich_tables(c: Comparison) -> list[Any]:
    """The terminal's tables: what differs, then the paired differences."""
    from rich.table import Table

    tables = []
    if not c.settings.empty:
        t = Table(title="what differs", title_justify="left")
        for col in c.settings.columns:
            t.add_column(str(col))
        for row in c.settings.itertuples(index=False):
            t.add_row(*map(str, row))
        tables.append(t)
    if not c.paired.empty:
        text = paired_text(c.paired)
        t = Table(title=f"paired differences against {c.labels[0]} (same map and noise seed)",
                  title_justify="left")
        for col in text.columns:
            t.add_column(str(col), justify="left" if col in ("case", "campaign", "against",
                                                              "metric") else "right")
        for row in text.itertuples(index=False):
            t.add_row(*map(str, row))
        tables.append(t)
    return tables


# ---- missions ----------------------------------------------------------------------------------

def _missions(folders: list[Path], labels: list[str]) -> Comparison:
    from missionsim.mission_files import read_mission
    from missionsim.report.figures import grid_of

    loaded = []
    for folder, name in zip(folders, labels):
        summary, steps, plans = read_mission(folder)
        loaded.append((name, summary, steps, plans, grid_of(summary["config"])))
    keys = ["outcome", "path_length", "mission_time", "travel_steps", "terrain_cost", "damage",
            "fault_eom_true", "accomplished", "replans", "infeasible_replans"]
    table = pd.DataFrame([{"mission": name, **{k: s.get(k) for k in keys}}
                          for name, s, *_ in loaded])
    maps = len({g.terrain.tobytes() for *_, g in loaded})
    note = (f"{len(loaded)} missions on {maps} map{'s' * (maps != 1)}"
            + ("" if maps == 1 else " (one panel per map)"))
    settings = settings_diff(labels, [mission_settings(s) for _, s, *_ in loaded])
    return Comparison("mission", folders, labels, settings, table, pd.DataFrame(), note,
                      loaded=loaded)


# ---- campaigns ---------------------------------------------------------------------------------

def _campaign_runs(folder: Path) -> tuple[pd.DataFrame, dict]:
    from missionsim.campaign.store import (
        read_manifest,
        read_runs,
    )

    manifest = read_manifest(folder)
    runs = read_runs(folder, manifest)  # runs.parquet, or what is on disk of an unfinished one
    return runs, manifest


def paired_across(runs: Sequence[pd.DataFrame], labels: Sequence[str],
                  metrics: Sequence[str], point_keys: Sequence[str],
                  maps: int | None) -> pd.DataFrame:
    """For every case the campaigns share, each campaign paired against the first on the runs
    with the same case, sweep point and replication *and* the same noise seed and map seed."""
    from missionsim.report.paired import paired_differences

    first = runs[0]
    tables = []
    for case in dict.fromkeys(first.case):
        for other, label in zip(runs[1:], labels[1:]):
            if case not in set(other.case):
                continue
            key = ["replication", *point_keys]
            same = ["seed", *(["map.seed"] if "map.seed" in first and "map.seed" in other
                              else [])]
            a = first[first.case == case]
            b = other[other.case == case]
            joined = a[key + same].merge(b[key + same], on=key, suffixes=("", "_b"))
            shared = joined[np.logical_and.reduce(
                [joined[s].to_numpy() == joined[f"{s}_b"].to_numpy() for s in same])][key]
            if shared.empty:
                continue
            pair = pd.concat([a.merge(shared, on=key).assign(case=labels[0]),
                              b.merge(shared, on=key).assign(case=label)])
            t = paired_differences(pair, labels[0], metrics, point_keys, maps)
            tables.append(t.assign(**{"compared case": case}))
    if not tables:
        return pd.DataFrame()
    table = pd.concat(tables, ignore_index=True)
    return table[["compared case", *[c for c in table.columns if c != "compared case"]]]


def case_colour_map(runs: pd.DataFrame, group_keys: list[str]) -> dict[str, Any]:
    """A colour per group label of a comparison's runs (``campaign: case``): one per case, in
    the order the cases first appear, the same in every campaign."""
    from missionsim.report.canvas import case_colours
    from missionsim.report.figures import group_labels

    labels, names = group_labels(runs, group_keys)
    cases = list(dict.fromkeys(runs["compared case"])) if len(runs) else []
    colours = dict(zip(cases, case_colours(len(cases))))
    of = dict(zip(labels, runs["compared case"]))
    return {n: colours[of[n]] for n in names}


def _campaigns(folders: list[Path], labels: list[str]) -> Comparison:
    from missionsim.campaign.summary import interval_caption, summarize
    from missionsim.report import compact_summary

    loaded = [_campaign_runs(f) for f in folders]
    for _, manifest in loaded:  # a plugin's metrics, also where it is not installed
        plugins.record_metrics(manifest.get("metrics"))
    group_sets = [m.get("group_keys", ["case"]) for _, m in loaded]
    point_keys = [k for k in group_sets[0][1:] if all(k in g for g in group_sets)]
    parts = []
    for (r, _), label in zip(loaded, labels):
        names = r.case.astype(str)
        parts.append(r.assign(case=label + ": " + names).assign(campaign=label)
                     .assign(**{"compared case": names}))
    combined = pd.concat(parts, ignore_index=True)
    cases = list(dict.fromkeys(combined["compared case"]))  # a case's campaigns side by side
    order = combined["compared case"].map({c: i for i, c in enumerate(cases)})
    combined = combined.assign(_order=order).sort_values(["_order"], kind="stable") \
        .drop(columns="_order").reset_index(drop=True)
    group_keys = ["case", *point_keys]
    stats = summarize(combined, group_keys)
    summary = compact_summary(stats, group_keys)
    maps = {m.get("maps") for _, m in loaded}
    metrics = [m for m in ("fault_eom_true", "damage", "mission_time", "terrain_cost")
               if all(m in r for r, _ in loaded)]
    table = paired_across([r for r, _ in loaded], labels, metrics, point_keys,
                          maps.pop() if len(maps) == 1 else None)
    note = f"{len(folders)} campaigns, {len(combined)} runs; summary: " \
        f"{interval_caption(list(stats.maps))}"
    if table.empty:
        note += "; they share no map and noise seed, so no run is paired"
    else:
        note += (f"; {int(table.pairs.max())} runs a case paired on the same map and noise "
                 f"seed against {labels[0]} (paired.csv)")
    settings = settings_diff(labels, [campaign_settings(f, m) for f, (_, m)
                                      in zip(folders, loaded)])
    return Comparison("campaign", folders, labels, settings, summary, table, note,
                      runs=combined, group_keys=group_keys, point_keys=point_keys,
                      metrics=metrics)


def _campaign_figures(c: Comparison, out: Path, figures: Path) -> list[tuple[Path, str]]:
    from missionsim.outputs import atomic_write_text
    from missionsim.report.comparisons import paired_figure
    from missionsim.report.figures import campaign_figures

    assert c.runs is not None
    made = campaign_figures(c.runs, c.group_keys, "compare", figures, colours=c.colours)
    if c.paired.empty:
        return made
    atomic_write_text(out / "paired.csv", c.paired.to_csv(index=False))
    for metric in c.metrics:
        for case, part in c.paired[c.paired.metric == metric].groupby("compared case",
                                                                       sort=False):
            name = f"paired_{metric}_{_slug(str(case))}.png"
            made.append((paired_figure(part.assign(baseline=c.labels[0]), metric,
                                       c.point_keys[0] if c.point_keys else None,
                                       c.point_keys[1:], f"case {case}", figures / name),
                         f"{metric_label(metric)} of case {case}: every campaign paired "
                         f"against {c.labels[0]} on the same map and noise seed"))
    return made


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(text))
