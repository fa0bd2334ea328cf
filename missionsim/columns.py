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


def _kind(v: object) -> str | None:
    """``"text"``, ``"number"`` (bool, int, float) or None (missing: None or NaN)."""
    if v is None or (isinstance(v, float) and v != v):
        return None
    return "text" if isinstance(v, str) else "number"


def one_kind(values: list) -> list:
    """The values of one summary column across runs, of one kind so a parquet column holds
    them: numbers and text in one column (an observer's int in some runs, str in others)
    become text; bools among other numbers become numbers (1 and 0); missing stays missing.
    Values of one kind are returned as they are."""
    kinds = {_kind(v) for v in values} - {None}
    if kinds == {"text", "number"}:
        return [v if _kind(v) is None else str(v) for v in values]
    if kinds == {"number"}:
        types = {type(v) for v in values if _kind(v) is not None}
        if bool in types and len(types) > 1:
            return [int(v) if isinstance(v, bool) else v for v in values]
    return values
