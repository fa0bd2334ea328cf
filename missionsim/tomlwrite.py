"""A small TOML writer for the files missionsim writes itself (the archived base scenario of a
campaign): top-level scalars, then one table per section (and a sub-table per mapping in it,
as ``[truth.fault]``); strings, numbers, booleans, lists of
them.  ``None`` (a key left at "no value") is left out, as a TOML file would leave it out."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _key(k: str) -> str:
    bare = k.replace("_", "").replace("-", "").isalnum() and k.isascii()
    return k if bare else json.dumps(k)


def dumps(data: Mapping[str, Any], header: str = "") -> str:
    """TOML text of ``data``: scalars and lists at the top, one ``[table]`` per mapping."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    tables = []
    for k, v in data.items():
        if isinstance(v, Mapping):
            tables.append((k, v))
        elif v is not None:
            lines.append(f"{_key(k)} = {_value(v)}")
    for name, table in tables:
        lines += _table([name], table)
    return "\n".join(lines) + "\n"


def _table(path: list[str], table: Mapping[str, Any]) -> list[str]:
    """``[a.b]`` and its values, then its sub-tables (``[truth.fault]``) in turn."""
    values = [f"{_key(k)} = {_value(v)}" for k, v in table.items()
              if v is not None and not isinstance(v, Mapping)]
    only_tables = not values and any(isinstance(v, Mapping) for v in table.values())
    lines = [] if only_tables else ["", "[" + ".".join(map(_key, path)) + "]", *values]
    for k, v in table.items():
        if isinstance(v, Mapping):
            lines += _table([*path, k], v)
    return lines
