"""Per-case statistics of a campaign: mean, standard deviation and 95% confidence interval of
every metric, success and failure rates; as a DataFrame (summary.csv) and as a rich table.

The interval of a mean is Student's t: mean ± t(0.975, n−1)·s/√n over the ``ok`` runs (NaN for
n < 2).  The interval of the success rate is Wilson's score interval over all runs.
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
from scipy.special import stdtrit

Z95 = 1.959963984540054  # the 97.5% point of N(0, 1)

#: The columns of the terminal table: (metric, heading, format of mean and half-width).
DISPLAY = [("path_length", "path length", "{:.2f}"), ("travel_steps", "travel steps", "{:.1f}"),
           ("mission_time", "mission time [s]", "{:.1f}"),
           ("terrain_cost", "terrain cost", "{:.2f}"), ("fault_eom_true", "fault at end", "{:.1f}")]


def metric_columns(runs: pd.DataFrame, exclude: Sequence[str]) -> list[str]:
    """The numeric summary columns of a runs table (inputs and identity excluded)."""
    skip = {"case", "replication", "seed", "status", "error", "run", *exclude}
    return [c for c in runs.columns
            if c not in skip and is_numeric_dtype(runs[c]) and not is_bool_dtype(runs[c])]


def mean_ci(values: np.ndarray) -> tuple[int, float, float, float, float]:
    """n, mean, standard deviation (n−1) and the 95% t interval of the finite values."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return 0, math.nan, math.nan, math.nan, math.nan
    mean = float(x.mean())
    if n < 2:
        return n, mean, math.nan, math.nan, math.nan
    sd = float(x.std(ddof=1))
    half = float(stdtrit(n - 1, 0.975)) * sd / math.sqrt(n)
    return n, mean, sd, mean - half, mean + half


def wilson(successes: int, n: int) -> tuple[float, float]:
    """Wilson's 95% score interval of a proportion."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1 + Z95 ** 2 / n
    centre = (p + Z95 ** 2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95 ** 2 / (4 * n * n)) / denom
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def summarize(runs: pd.DataFrame, group_keys: list[str],
              exclude: Sequence[str] = ()) -> pd.DataFrame:
    """One row per group (case and sweep point, in run order) with rates and statistics."""
    metrics = metric_columns(runs, [*group_keys, *exclude])
    rows = []
    for key, group in runs.groupby(group_keys, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        ok = group[group.status == "ok"]
        n = len(group)
        goal = int((ok["outcome"] == "goal_reached").sum()) if "outcome" in ok else 0
        failed = int((group.status == "failed").sum())
        lo, hi = wilson(goal, n)
        row = dict(zip(group_keys, key))
        row.update(runs=n, ok=len(ok), failed=failed, goal_reached=goal,
                   success_rate=goal / n if n else math.nan, success_ci95_low=lo,
                   success_ci95_high=hi, failure_rate=failed / n if n else math.nan)
        for m in metrics:
            _, mean, sd, low, high = mean_ci(ok[m].to_numpy(dtype=float, na_value=np.nan))
            row.update({f"{m}_mean": mean, f"{m}_std": sd, f"{m}_ci95_low": low,
                        f"{m}_ci95_high": high})
        rows.append(row)
    return pd.DataFrame(rows)


def summary_table(summary: pd.DataFrame, group_keys: list[str], title: str,
                  width: int | None = None) -> Table:
    """The terminal table: one row per group, ``mean ± 95% half-width`` per shown metric.

    With ``width`` (the terminal's), metrics are left out from the right until the table fits
    without wrapping a number (the fault at end, the paper's last column, stays), and the
    caption says which; summary.csv has them all.
    """
    every = [(m, h, f) for m, h, f in DISPLAY if f"{m}_mean" in summary]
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


def _table(summary: pd.DataFrame, group_keys: list[str], title: str, shown: list,
           left_out: list[str] | None = None) -> Table:
    uniform_runs = summary["runs"].nunique() == 1
    failures = bool(summary["failed"].any())
    per = f", {summary['runs'].iloc[0]} runs each" if uniform_runs and len(summary) else ""
    caption = ("mean ± half-width of the 95% confidence interval (t) over the ok runs; "
               "success: goal reached")
    if left_out:
        caption += f"; left out to fit the terminal: {', '.join(left_out)} (summary.csv has them)"
    table = Table(title=f"{title}{per}", box=box.SIMPLE_HEAD, caption=caption)
    for k in group_keys:
        table.add_column(k, style="bold", no_wrap=True)
    headings = [*(["runs"] if not uniform_runs else []), "success",
                *(["failed"] if failures else [])]
    for heading in headings:
        table.add_column(heading, justify="right", no_wrap=True)
    for _, heading, _ in shown:
        table.add_column(heading, justify="right", no_wrap=True)
    for _, row in summary.iterrows():
        cells: list = [Text(str(row[k])) for k in group_keys]
        if not uniform_runs:
            cells.append(str(row["runs"]))
        cells.append(f"{100 * row['success_rate']:.0f}%")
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
