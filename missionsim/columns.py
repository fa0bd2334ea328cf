"""The column names missionsim itself gives a campaign's runs table, besides the summary keys.

An observer's summary column (``missionsim_mission_finished``) may not take one of them: it
would clash with a run's identity in ``runs.parquet``, or with the column of an overridden
scenario key (a dotted name).
"""

from __future__ import annotations

#: The identity columns of a run, in the order of ``runs.parquet``; ``run`` is its index.
IDENTITY = ("case", "replication", "seed", "status", "error")
RUN = "run"
#: the resolved scenario, the last entry of summary.json
CONFIG = "config"


def reserved_column(name: str) -> str | None:
    """Why ``name`` is reserved for a column of missionsim's own, or None."""
    if name in IDENTITY or name == RUN:
        return "a campaign's runs table names a run's identity with it"
    if name == CONFIG:
        return "summary.json keeps the resolved scenario under it"
    if "." in name:
        return "a dotted name is the column of an overridden scenario key in a campaign"
    return None
