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

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from missionsim.errors import MissionsimError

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


def compare(dirs: Sequence[str | Path], out: str | Path) -> Report:
    """Compare mission folders or campaign folders into ``out`` (figures/ and index.html)."""
    from missionsim.report import Report

    folders = [Path(d) for d in dirs]
    if len(folders) < 2:
        raise MissionsimError("compare: give at least two mission or campaign folders")
    kinds = {_kind(f) for f in folders}
    if len(kinds) > 1:
        raise MissionsimError("compare: give mission folders or campaign folders, not both")
    from missionsim.outputs import check_output_folder

    out = Path(out)
    check_output_folder(out, ("compare",), "missionsim compare")
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    labels = _labels(folders)
    if kinds == {"mission"}:
        made, table, note = _missions(folders, labels, figures)
    else:
        made, table, note = _campaigns(folders, labels, out, figures)
    from missionsim.outputs import COMPARE_MANIFEST, atomic_write_text
    from missionsim.report.html import write_index

    atomic_write_text(out / COMPARE_MANIFEST, json.dumps(
        {"kind": "compare", "folders": [str(f.absolute()) for f in folders]}, indent=2) + "\n")
    title = "compare " + ", ".join(labels)
    index = write_index(out, title, made, table, note)
    return Report(index, [p for p, _ in made])


# ---- missions ----------------------------------------------------------------------------------

def _missions(folders, labels, figures):
    from missionsim.mission_files import read_mission
    from missionsim.report.figures import grid_of, missions_figure

    loaded = []
    for folder, name in zip(folders, labels):
        summary, steps, plans = read_mission(folder)
        loaded.append((name, summary, steps, plans, grid_of(summary["config"])))
    path = missions_figure(loaded, figures / "missions.png")
    keys = ["outcome", "path_length", "mission_time", "travel_steps", "terrain_cost", "damage",
            "fault_eom_true", "accomplished", "replans", "infeasible_replans"]
    table = pd.DataFrame([{"mission": name, **{k: s.get(k) for k in keys}}
                          for name, s, *_ in loaded])
    maps = len({g.terrain.tobytes() for *_, g in loaded})
    note = (f"{len(loaded)} missions on {maps} map{'s' * (maps != 1)}"
            + ("" if maps == 1 else " (one panel per map)"))
    return [(path, "The missions: paths on the map, fault, load and speed against time")], \
        table, note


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


def _campaigns(folders, labels, out, figures):
    from missionsim.campaign.summary import interval_caption, summarize
    from missionsim.outputs import atomic_write_text
    from missionsim.report import compact_summary
    from missionsim.report.comparisons import paired_figure
    from missionsim.report.figures import campaign_figures

    loaded = [_campaign_runs(f) for f in folders]
    group_sets = [m.get("group_keys", ["case"]) for _, m in loaded]
    point_keys = [k for k in group_sets[0][1:] if all(k in g for g in group_sets)]
    combined = pd.concat([r.assign(case=label + ": " + r.case.astype(str))
                          for (r, _), label in zip(loaded, labels)], ignore_index=True)
    group_keys = ["case", *point_keys]
    made = campaign_figures(combined, group_keys, "compare", figures)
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
        atomic_write_text(out / "paired.csv", table.to_csv(index=False))
        note += (f"; {int(table.pairs.max())} runs a case paired on the same map and noise "
                 f"seed against {labels[0]} (paired.csv)")
        for metric in metrics:
            for case, part in table[table.metric == metric].groupby("compared case", sort=False):
                name = f"paired_{metric}_{_slug(case)}.png"
                made.append((paired_figure(part.assign(baseline=labels[0]), metric,
                                           point_keys[0] if point_keys else None,
                                           point_keys[1:], f"case {case}", figures / name),
                             f"{metric} of case {case}: every campaign paired against "
                             f"{labels[0]} on the same map and noise seed"))
    return made, summary, note


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(text))
