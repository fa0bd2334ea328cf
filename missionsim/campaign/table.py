"""The runs table of a campaign (``runs.parquet``) from its run records, in memory: one row
per run, identity, status, the overridden keys' values and the summary scalars.  The store
streams the same table from its shards (:mod:`.assembly`), whose types this function sets."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pandas as pd

from missionsim.campaign.expansion import unset_value
from missionsim.columns import IDENTITY, RUN, one_kind
from missionsim.kernel.mission import SUMMARY_SCALARS as MISSION_SUMMARY_SCALARS

__all__ = ["SUMMARY_SCALARS", "runs_frame"]

#: The summary columns of a runs table whose runs all failed (the seed has its own column)
SUMMARY_SCALARS = [k for k in MISSION_SUMMARY_SCALARS if k != "seed"]


def runs_frame(records: dict[int, dict[str, Any]], override_keys: list[str],
               base: dict[str, Any]) -> pd.DataFrame:
    """One row per run: identity, status, the overridden keys' values, the summary scalars."""
    summary_keys: dict[str, None] = {}
    for i in sorted(records):
        summary_keys.update(dict.fromkeys(records[i].get("summary", {})))
    taken = {"seed", *override_keys}  # the seed column; an overridden top-level key (``name``)
    metric_keys = [k for k in (list(summary_keys) or SUMMARY_SCALARS) if k not in taken]
    rows = []
    for i in sorted(records):
        r = records[i]
        overrides = r.get("overrides", {})
        summary = r.get("summary", {})
        row = [r["case"], r["replication"], r["seed"], r["status"], r.get("error")]
        # a key the run does not set: the base's value, unless the run's component has none
        row += [overrides[k] if k in overrides else unset_value(k, overrides, base)
                for k in override_keys]
        row += [summary.get(k, np.nan) for k in metric_keys]
        row.append(i)
        rows.append(row)
    frame = pd.DataFrame(rows, columns=[*IDENTITY, *override_keys, *metric_keys, RUN])
    frame["error"] = frame["error"].astype(pd.StringDtype())  # the same dtype with no failures
    for k in metric_keys:  # a column of several kinds (int in some runs, text in others)
        if frame[k].dtype == object:
            frame[k] = pd.Series(one_kind(frame[k].tolist()), index=frame.index)
    for k in override_keys:  # list values (vehicle.speeds) as text, so every column is flat
        if frame[k].map(lambda v: isinstance(v, (list, dict))).any():
            frame[k] = frame[k].map(json.dumps)
    return frame

