"""Per-case statistics of a campaign: mean, standard deviation and 95% confidence interval of
every metric, success and failure rates; as a DataFrame (summary.csv) and as a rich table.

The intervals take the map as the unit where a group's runs lie on several maps
(:mod:`missionsim.campaign.intervals`): the mean's is Student's t with the cluster-robust
variance over the ``ok`` runs, the success rate's Wilson's at the effective size over all runs.
On one map they are the per-run t and Wilson intervals (NaN for n < 2).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from pandas.api.types import is_bool_dtype, is_numeric_dtype
from rich import box
from rich.console import Console
from rich.measure import Measurement
from rich.table import Table
from rich.text import Text

from missionsim.campaign.intervals import (
    MAP_PREFIX,
    count_units,
    map_units,
    mean_ci,
    proportion_ci,
    unit_text,
)

#: The columns of the terminal table: (metric, heading, format of mean and half-width).
DISPLAY = [("path_length", "path length", "{:.2f}"), ("travel_steps", "travel steps", "{:.1f}"),
           ("mission_time", "mission time [s]", "{:.1f}"),
           ("terrain_cost", "terrain cost", "{:.2f}"), ("fault_eom_true", "fault at end", "{:.1f}")]


def metric_columns(runs: pd.DataFrame, exclude: Sequence[str]) -> list[str]:
    """The numeric summary columns of a runs table (inputs and identity excluded)."""
    skip = {"case", "replication", "seed", "status", "error", "run", *exclude}
    return [c for c in runs.columns
            if c not in skip and not str(c).startswith(MAP_PREFIX)
            and is_numeric_dtype(runs[c]) and not is_bool_dtype(runs[c])]


def summarize(runs: pd.DataFrame, group_keys: list[str],
              exclude: Sequence[str] = ()) -> pd.DataFrame:
    """One row per group (case and sweep point, in run order) with rates and statistics; the
    ``maps`` a group's runs lie on are the unit of its intervals."""
    metrics = metric_columns(runs, [*group_keys, *exclude])
    rows = []
    for key, group in runs.groupby(group_keys, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        units = map_units(group)
        is_ok = (group.status == "ok").to_numpy()
        ok = group[is_ok]
        ok_units = None if units is None else units[is_ok]
        n = len(group)
        hit = (group["outcome"] == "goal_reached").to_numpy() & is_ok if "outcome" in group \
            else np.zeros(n, dtype=bool)
        goal = int(hit.sum())
        failed = int((group.status == "failed").sum())
        lo, hi = proportion_ci(hit, units)
        row = dict(zip(group_keys, key))
        row.update(runs=n, maps=count_units(units), ok=len(ok), failed=failed,
                   goal_reached=goal, success_rate=goal / n if n else math.nan,
                   success_ci95_low=lo, success_ci95_high=hi,
                   failure_rate=failed / n if n else math.nan)
        for m in metrics:
            values = ok[m].to_numpy(dtype=float, na_value=np.nan)
            _, mean, sd, low, high = mean_ci(values, ok_units)
            if m in SHARES:
                keep = np.isfinite(values)
                low, high = proportion_ci(values[keep] > 0.5,
                                          None if ok_units is None else ok_units[keep])
            row.update({f"{m}_mean": mean, f"{m}_std": sd, f"{m}_ci95_low": low,
                        f"{m}_ci95_high": high})
        rows.append(row)
    return pd.DataFrame(rows)


#: Per-mission 0/1 flags whose mean is a share (health.calibration): their interval is a
#: proportion's, Wilson's with the map as the unit, never outside [0, 1].
SHARES = ("covered_first", "covered_mid", "covered_last", "rul_alpha_lambda")


def summary_table(summary: pd.DataFrame, group_keys: list[str], title: str,
                  width: int | None = None) -> Table:
    """The terminal table: one row per group, ``mean ± 95% half-width`` per shown metric.

    With ``width`` (the terminal's), metrics are left out from the right until the table fits
    without wrapping a number (the fault at end, the paper's last column, stays), and the
    caption says which; summary.csv has them all.
    """
    every = [(m, h, f) for m, h, f in DISPLAY if f"{m}_mean" in summary]
    # the observers' numeric columns, before the fault at end (the first to go when narrow)
    every[-1:-1] = [(m, m, "{:.4g}") for m in observer_metrics(summary)]
    shown = list(every)
    while True:
        left_out = [h for m, h, f in every if (m, h, f) not in shown]
        table = _table(summary, group_keys, title, shown, left_out)
        if width is None or len(shown) <= 1:
            return table
        console = Console(width=10_000, file=io.StringIO())
        if Measurement.get(console, console.options, table).maximum <= width:
            return table
        shown = shown[:-2] + shown[-1:]


def observer_metrics(summary: pd.DataFrame) -> list[str]:
    """The metrics of a summary that no built-in summary key gives: observers' columns."""
    from missionsim.kernel.mission import SUMMARY_SCALARS

    builtin = set(SUMMARY_SCALARS)
    return [c[:-len("_mean")] for c in summary.columns
            if c.endswith("_mean") and c[:-len("_mean")] not in builtin
            and "." not in c]  # an overridden key is an input, not a metric


def interval_caption(maps: Sequence[int]) -> str:
    """What the intervals of a summary are over, given each group's number of maps."""
    several = [m > 1 for m in maps]
    if several and all(several):
        return ("mean ± half-width of the 95% confidence interval with the map as the unit "
                "(t over the maps, cluster-robust) of the ok runs; success: goal reached "
                "(Wilson, clustered by map)")
    if not any(several):
        return ("mean ± half-width of the 95% confidence interval (t) over the ok runs, all on "
                "one map: the intervals are about that map; success: goal reached (Wilson)")
    return ("mean ± half-width of the 95% confidence interval, with the map as the unit where a "
            "row's runs lie on several maps, over the runs where on one; success: goal reached "
            "(Wilson, clustered likewise)")


def _share(row: pd.Series) -> str:
    """The success rate with its interval, e.g. ``95% [87, 98]``."""
    rate = float(row["success_rate"])
    low = float(row.get("success_ci95_low", math.nan))
    high = float(row.get("success_ci95_high", math.nan))
    if not (math.isfinite(low) and math.isfinite(high)):
        return f"{100 * rate:.0f}%"
    return f"{100 * rate:.0f}% [{100 * low:.0f}, {100 * high:.0f}]"


def _units(summary: pd.DataFrame) -> list[str]:
    """Each row's runs as maps × seeds (``maps`` is 1 in a summary written before it)."""
    maps = summary["maps"] if "maps" in summary else pd.Series(1, index=summary.index)
    return [unit_text(int(r), int(m)) for r, m in zip(summary["runs"], maps)]


def _table(summary: pd.DataFrame, group_keys: list[str], title: str, shown: list,
           left_out: list[str] | None = None) -> Table:
    units = _units(summary)
    uniform = len(set(units)) == 1
    failures = bool(summary["failed"].any())
    per = f", {summary['runs'].iloc[0]} runs each: {units[0]}" if uniform and units else ""
    caption = interval_caption(list(summary["maps"]) if "maps" in summary else [1] * len(units))
    if left_out:
        caption += f"; left out to fit the terminal: {', '.join(left_out)} (summary.csv has them)"
    table = Table(title=f"{title}{per}", box=box.SIMPLE_HEAD, caption=caption)
    for k in group_keys:
        table.add_column(k, style="bold", no_wrap=True)
    headings = [*(["maps × seeds"] if not uniform else []), "success",
                *(["failed"] if failures else [])]
    for heading in headings:
        table.add_column(heading, justify="right", no_wrap=True)
    for _, heading, _ in shown:
        table.add_column(heading, justify="right", no_wrap=True)
    for (_, row), unit in zip(summary.iterrows(), units):
        cells: list = [Text(str(row[k])) for k in group_keys]
        if not uniform:
            cells.append(unit)
        cells.append(_share(row))
        if failures:
            cells.append(f"[red]{row['failed']}[/]" if row["failed"] else "0")
        for m, _, f in shown:
            mean, low, high = row[f"{m}_mean"], row[f"{m}_ci95_low"], row[f"{m}_ci95_high"]
            if not np.isfinite(mean):
                cells.append("–")
            elif np.isfinite(low):
                cells.append(f"{f.format(mean)} ± {f.format((high - low) / 2)}")
            else:
                cells.append(f.format(mean))
        table.add_row(*cells)
    return table
