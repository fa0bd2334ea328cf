"""Paired comparisons of a campaign's cases against a baseline case (``[report] baseline``).

Under common random numbers (the default) every case of replication r drives the same map with
the same noise seed, so a case and the baseline form *pairs*: same sweep point, same
replication.  For each metric the table gives the mean paired difference (case - baseline)
with a 95% interval, the win rate (the fraction of pairs where the case is *better* in the
metric's declared direction, :class:`missionsim.metrics.Metric`: lower fault, damage, time;
higher success or accomplishment; ties counted apart) with its interval, and the median ratio
oriented so that above 1 favours the case (baseline / case where lower is better, case /
baseline where higher is).  A metric declared with no direction gets no win rate (NaN) and the
ratio case / baseline.

Replications that share a map (``maps`` < replications) are not independent, so the unit of
the statistics is the map (:mod:`missionsim.campaign.intervals`): the interval of the mean
difference is Student's t over the maps with the cluster-robust variance (with equal pairs per
map, t over the per-map mean differences), and the interval of the win rate Wilson's at the
effective size over the maps, which never collapses to a point.  Without ``maps`` every pair is
its own unit (t over the pairs, Wilson's interval for the win rate).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from missionsim import plugins
from missionsim.campaign.intervals import mean_ci, proportion_ci

COLUMNS = ["case", "baseline", "metric", "better", "pairs", "units", "mean_diff",
           "diff_ci95_low", "diff_ci95_high", "win_rate", "win_ci95_low", "win_ci95_high",
           "tie_rate", "median_ratio"]
#: the columns of the statistics of one (case, metric), NaN where there are no pairs
STATS = COLUMNS[COLUMNS.index("mean_diff"):]


def paired_differences(runs: pd.DataFrame, baseline: str, metrics: Sequence[str],
                       point_keys: Sequence[str] = (),
                       maps: int | None = None) -> pd.DataFrame:
    """One row per (sweep point, case other than ``baseline``, metric), in run order.

    ``point_keys`` are the swept columns that tell sweep points apart; ``maps`` the campaign's
    number of random maps (replication r drives map r mod maps), or None.  On one map (None or
    1) every pair is its own unit and the intervals are about that map.
    """
    clustered = maps is not None and maps > 1
    ok = runs[runs.status == "ok"]
    keys = list(point_keys)
    base = ok[ok.case == baseline]
    rows = []
    cases = [c for c in dict.fromkeys(runs.case) if c != baseline]
    groups = [((), ok)] if not keys else list(ok.groupby(keys, sort=False, dropna=False))
    for point, group in groups:
        point = point if isinstance(point, tuple) else (point,)
        b = base
        for k, v in zip(keys, point):
            b = b[b[k] == v]
        b = b.set_index("replication")
        for case in cases:
            c = group[group.case == case].set_index("replication")
            common = c.index.intersection(b.index)
            for metric in metrics:
                if metric not in c:
                    continue
                x = c.loc[common, metric].to_numpy(dtype=float)
                y = b.loc[common, metric].to_numpy(dtype=float)
                keep = np.isfinite(x) & np.isfinite(y)
                unit = np.asarray(common) % maps if clustered else np.asarray(common)
                declared = plugins.metric(metric)
                direction = declared.direction
                stats = _pair_stats(x[keep], y[keep], unit[keep], clustered, direction)
                rows.append({**dict(zip(keys, point)), "case": case, "baseline": baseline,
                             "metric": metric, "better": declared.better, **stats})
    return pd.DataFrame(rows, columns=[*keys, *COLUMNS])


def _pair_stats(x: np.ndarray, y: np.ndarray, unit: np.ndarray, clustered: bool,
                direction: str | None = "lower") -> dict:
    """The statistics of the pairs (case ``x``, baseline ``y``); a win is a better case value
    in ``direction`` ("lower", "higher"; None: no win rate)."""
    d = x - y
    n = d.size
    out = {"pairs": n, "units": int(np.unique(unit).size) if n else 0}
    if n == 0:
        return {**out, **dict.fromkeys(STATS, math.nan)}
    win, tie = (d > 0 if direction == "higher" else d < 0), d == 0
    clusters = unit if clustered else None
    _, mean, _, low, high = mean_ci(d, clusters)
    w_low, w_high = proportion_ci(win, clusters) if direction else (math.nan, math.nan)
    pos = (x > 0) & (y > 0)
    top, bottom = (y, x) if direction == "lower" else (x, y)  # above 1 favours the case
    ratio = float(np.median(top[pos] / bottom[pos])) if pos.any() else math.nan
    return {**out, "mean_diff": mean,
            "diff_ci95_low": low, "diff_ci95_high": high,
            "win_rate": float(win.mean()) if direction else math.nan,
            "win_ci95_low": w_low, "win_ci95_high": w_high, "tie_rate": float(tie.mean()),
            "median_ratio": ratio}
