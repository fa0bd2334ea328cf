"""``runs.parquet`` streamed from the shards and the records of a campaign folder.

The table is the one :func:`missionsim.campaign.store.runs_frame` builds from every record in
memory, column for column and type for type, but it is written a window of runs at a time
(:data:`WINDOW` rows, one row group each) and never held whole:

1. every source (each shard the index names, then the records of ``runs/`` as one more) gives
   its ``run`` column; the last source holding a run wins (a record over a shard, a later shard
   over an earlier one: a failed run that ran again);
2. the winning rows of each source give the kinds of every column (bool, int, float, text,
   missing...) and the first run of every set of summary keys (the columns' order); the
   types of the table are those pandas gives a table holding one value of each kind, as
   :func:`runs_frame` would (``runs_frame`` itself is asked);
3. each window of runs is taken from the sources that hold some of it, cast to those types
   (in Python only for a column of several kinds, whose values :func:`columns.one_kind` turns
   into one), sorted by run and written.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from missionsim.campaign.expansion import dotted_value
from missionsim.campaign.shards import column_values, encode, kind_of, shard_meta
from missionsim.campaign.table import SUMMARY_SCALARS, runs_frame
from missionsim.columns import IDENTITY, RUN

#: Runs per row group of the streamed ``runs.parquet``.
WINDOW = 1 << 16
_REPRESENTATIVE = {"bool": True, "int": 1, "float": 1.5, "str": "a", "none": None,
                   "json": [1.0]}


@dataclass
class Source:
    """A shard file (``path``) or a table in memory (the records of ``runs/``): ``load``
    gives some of its columns (None: all) with its metadata, ``meta`` is that metadata."""

    load: Callable[[list[str] | None], pa.Table]
    runs: np.ndarray
    wins: np.ndarray | None = None
    meta: dict[str, Any] | None = None


class ShardChanged(Exception):
    """A shard's bytes are no longer those its index entry names."""


def shard_source(path: Path, sha256: str | None = None) -> Source:
    """The shard at ``path``, read a whole file at a time; with ``sha256``, every read checks
    the bytes it parses against it (:class:`ShardChanged` if they differ)."""
    import hashlib

    import pyarrow.parquet as pq

    def load(columns: list[str] | None) -> pa.Table:
        try:
            data = path.read_bytes()
        except OSError:
            raise ShardChanged(path) from None
        if sha256 is not None and hashlib.sha256(data).hexdigest() != sha256:
            raise ShardChanged(path)
        parquet = pq.ParquetFile(pa.py_buffer(data))
        table = parquet.read(columns=columns, use_threads=False)
        return table.replace_schema_metadata(parquet.schema_arrow.metadata)

    first = load(["run", "keys"])
    return Source(load, first.column("run").to_numpy(), meta=shard_meta(first))


def table_source(table: pa.Table) -> Source:
    return Source(lambda columns: table, table.column("run").to_numpy(), meta=shard_meta(table))


def records_source(records: Sequence[dict[str, Any]]) -> Source | None:
    return table_source(encode(list(records))) if records else None


def _present(table: pa.Table, key_sets: list, part: int, name: str) -> np.ndarray:
    """Which rows' records have the key ``name`` (part 0: overrides, 1: summary)."""
    has = np.array([name in ks[part] for ks in key_sets] or [False], dtype=bool)
    keys = table.column("keys").to_numpy()
    if has.all():
        return np.ones(len(keys), dtype=bool)
    return has[keys] if len(keys) else np.zeros(0, dtype=bool)


def _values(table: pa.Table, prefix: str, name: str) -> list[Any] | None:
    return column_values(table, prefix, name)


def _chooser_of(key: str) -> str | None:
    """The dotted key that chooses the component of ``key``'s section (``cost.method``), or
    None for a section no plugin fills."""
    from missionsim.config.schema import PLUGIN_SECTIONS

    kind = PLUGIN_SECTIONS.get(key.partition(".")[0])
    return f"{key.partition('.')[0]}.{kind.key}" if kind is not None else None


def _joined(tables: list[pa.Table]) -> tuple[pa.Table, list]:
    """Tables of one layout as one, their ``keys`` renumbered into the key sets of all."""
    if len(tables) == 1:
        return tables[0], shard_meta(tables[0]).get("key_sets", [])
    sets: dict[tuple[tuple[str, ...], tuple[str, ...]], int] = {}
    parts = []
    for table in tables:
        own = shard_meta(table).get("key_sets", [])
        codes = np.array([sets.setdefault((tuple(o), tuple(s)), len(sets)) for o, s in own]
                         or [0], dtype=np.int32)
        keys = table.column("keys").to_numpy()
        renumbered = pa.array(codes[keys] if len(keys) else np.zeros(0, np.int32), pa.int32())
        parts.append(table.set_column(table.schema.get_field_index("keys"), "keys",
                                      renumbered).replace_schema_metadata(None))
    return pa.concat_tables(parts), [[list(o), list(s)] for o, s in sets]


class RunsTable:
    """The runs table of some sources, computed in passes over them and written in windows
    (``to_parquet``: what :func:`missionsim.outputs.atomic_write_parquet` calls)."""

    def __init__(self, sources: list[Source], n_runs: int, override_keys: list[str],
                 base: dict[str, Any]) -> None:
        self.sources = sources
        self.n_runs = n_runs
        self.override_keys = override_keys
        self.base = base
        self.defaults = {k: dotted_value(base, k) for k in override_keys}
        #: a key whose section's component some run chooses (``cost.epsilon`` beside
        #: ``cost.method``): its value where a run does not set it depends on that run's choice
        #: (:func:`missionsim.campaign.expansion.unset_value`), as in :func:`runs_frame`
        self.choosers = {k: c for k in override_keys
                         if (c := _chooser_of(k)) is not None and c in override_keys and c != k}
        owner = np.full(n_runs, -1, dtype=np.int64)
        for i, s in enumerate(sources):
            owner[s.runs] = i
        self.owner = owner
        for i, s in enumerate(sources):
            s.wins = owner[s.runs] == i
        self._plan()

    def missing(self) -> np.ndarray:
        """The runs no source holds."""
        return np.flatnonzero(self.owner < 0)

    # ---- pass 2: kinds, column order, types --------------------------------------------------

    def _plan(self) -> None:
        """The kinds of every column's winning values (``missing``: a run whose record lacks
        the key), the order of the summary columns, and the table's types."""
        kinds: dict[str, set[str]] = {f"o:{k}": set() for k in self.override_keys}
        present: dict[str, int] = {}  # winning rows that have the key
        first: dict[tuple[str, ...], int] = {}
        winners = 0
        for s in self.sources:
            assert s.wins is not None
            if not s.wins.any():
                continue
            winners += int(s.wins.sum())
            meta = s.meta if s.meta is not None else shard_meta(s.load([]))
            if s.wins.all() and "counts" in meta:  # every row wins: the shard's own summary
                for (o_keys, s_keys), low, count in zip(meta["key_sets"], meta["first"],
                                                        meta["counts"]):
                    first[tuple(s_keys)] = min(first.get(tuple(s_keys), low), low)
                    for name in [*(f"o:{k}" for k in o_keys), *(f"s:{k}" for k in s_keys)]:
                        present[name] = present.get(name, 0) + count
                for name, found in meta["kinds"].items():
                    kinds.setdefault(name, set()).update(found)
                continue
            table = s.load(None)
            key_sets = shard_meta(table).get("key_sets", [])
            keys = table.column("keys").to_numpy()
            for kid, (_, s_keys) in enumerate(key_sets):
                rows = s.wins & (keys == kid)
                if rows.any():
                    low = int(s.runs[rows].min())
                    first[tuple(s_keys)] = min(first.get(tuple(s_keys), low), low)
            for part, prefix in ((0, "o"), (1, "s")):
                for name in {n for ks in key_sets for n in ks[part]}:
                    rows = s.wins & _present(table, key_sets, part, name)
                    present[f"{prefix}:{name}"] = (present.get(f"{prefix}:{name}", 0)
                                                   + int(rows.sum()))
                    kinds.setdefault(f"{prefix}:{name}", set()).update(
                        self._kinds(table, prefix, name, rows))
        ordered: dict[str, None] = {}
        for t, _ in sorted(first.items(), key=lambda kv: kv[1]):
            ordered.update(dict.fromkeys(t))
        taken = {"seed", *self.override_keys}
        self.metric_keys = [k for k in (list(ordered) or SUMMARY_SCALARS) if k not in taken]
        self.okinds = {}
        for k in self.override_keys:
            found = kinds.get(f"o:{k}", set())
            if present.get(f"o:{k}", 0) < winners:  # a run that does not override it
                found = found | {kind_of(self.defaults[k])}
                if k in self.choosers:  # or the default of another component, or none
                    found = found | {"none"}
            self.okinds[k] = found
        self.skinds = {}
        for k in self.metric_keys:
            found = kinds.get(f"s:{k}", set())
            if present.get(f"s:{k}", 0) < winners:
                found = found | {"missing"}
            self.skinds[k] = found
        self.schema = self._schema()

    @staticmethod
    def _kinds(table: pa.Table, prefix: str, name: str, rows: np.ndarray) -> set[str]:
        if not rows.any():
            return set()
        if f"{prefix}:{name}" in table.column_names:
            col = table.column(f"{prefix}:{name}")
            kinds = set()
            nulls = col.is_null().to_numpy(zero_copy_only=False)
            if (rows & nulls).any():
                kinds.add("none")
            if (rows & ~nulls).any():
                kinds.add({pa.bool_(): "bool", pa.int64(): "int", pa.float64(): "float",
                           pa.string(): "str"}[col.type])
            return kinds
        values = _values(table, prefix, name) or []
        return {kind_of(v) for v, r in zip(values, rows) if r}

    def _schema(self) -> pa.Schema:
        """The types :func:`runs_frame` gives a table of one value of each kind found."""
        width = max([1, *map(len, self.okinds.values()), *map(len, self.skinds.values())])
        okinds = {k: sorted(v) or ["none"] for k, v in self.okinds.items()}
        skinds = {k: sorted(v) for k, v in self.skinds.items()}
        records = {}
        for j in range(width):
            summary = {k: _REPRESENTATIVE[v[j % len(v)]] for k, v in skinds.items()
                       if v and v[j % len(v)] != "missing"}
            records[j] = {"case": "a", "replication": 0, "seed": 0, "status": "ok",
                          "error": None, "summary": summary,
                          "overrides": {k: _REPRESENTATIVE[v[j % len(v)]]
                                        for k, v in okinds.items()}}
        frame = runs_frame(records, self.override_keys, {})
        for k in self.metric_keys:
            if k not in frame:  # every run lacks it
                frame[k] = np.nan
        frame = frame[[*IDENTITY, *self.override_keys, *self.metric_keys, RUN]]
        return pa.Schema.from_pandas(frame, preserve_index=False)

    # ---- pass 3: the windows -----------------------------------------------------------------

    def _column(self, table: pa.Table, key_sets: list, name: str, part: int,
                typ: pa.DataType) -> pa.Array:
        prefix = "o" if part == 0 else "s"
        n = table.num_rows
        if pa.types.is_null(typ):  # None in every run
            return pa.nulls(n)
        present = _present(table, key_sets, part, name) if n else np.zeros(0, bool)
        kinds = self.okinds[name] if part == 0 else self.skinds[name]
        numeric = kinds & {"bool", "int", "float"}
        python = (("json" in kinds) if part == 0 else
                  ("str" in kinds and numeric) or ("bool" in numeric and len(numeric) > 1))
        default = self.defaults.get(name) if part == 0 else None
        if part == 0 and name in self.choosers and not present.all():
            return self._chosen_column(table, key_sets, name, present, typ, kinds)
        typed = f"{prefix}:{name}" in table.column_names
        if not python and (typed or not present.any()):
            if typed:
                arr = pc.cast(table.column(f"{prefix}:{name}").combine_chunks(), typ,
                              safe=False)
            else:
                arr = pa.nulls(n, typ)
            if pa.types.is_floating(typ):
                arr = pc.if_else(pc.is_nan(arr), pa.scalar(None, typ), arr)
            fill = pa.scalar(default, typ) if part == 0 else pa.scalar(None, typ)
            return pc.if_else(pa.array(present), arr, fill)
        values = _values(table, prefix, name) or [None] * n
        out = [v if p else (default if part == 0 else np.nan) for v, p in zip(values, present)]
        if part == 0:
            out = [json.dumps(v) for v in out] if "json" in kinds else out
        elif "str" in kinds and numeric:
            out = [v if v is None or (isinstance(v, float) and v != v) else str(v)
                   for v in out]
        else:
            out = [int(v) if isinstance(v, bool) else v for v in out]
        return pa.array(out, type=typ, from_pandas=True)

    def _chosen_column(self, table: pa.Table, key_sets: list, name: str, present: np.ndarray,
                       typ: pa.DataType, kinds: set) -> pa.Array:
        """An override column whose unset value depends on the component each run chooses."""
        from missionsim.campaign.expansion import unset_value

        n = table.num_rows
        chooser = self.choosers[name]
        chosen = _values(table, "o", chooser) or [None] * n
        chose = _present(table, key_sets, 0, chooser)
        values = _values(table, "o", name) or [None] * n
        out = [v if p else unset_value(name, {chooser: c} if cp else {}, self.base)
               for v, p, c, cp in zip(values, present, chosen, chose)]
        if "json" in kinds:
            out = [json.dumps(v) for v in out]
        return pa.array(out, type=typ, from_pandas=True)

    def _piece(self, table: pa.Table, key_sets: list | None = None) -> pa.Table:
        if key_sets is None:
            key_sets = shard_meta(table).get("key_sets", [])
        arrays = []
        for f in self.schema:
            if f.name in IDENTITY or f.name == RUN:
                col = table.column("run" if f.name == RUN else f.name).combine_chunks()
                arrays.append(pc.cast(col, f.type))
            elif f.name in self.okinds:
                arrays.append(self._column(table, key_sets, f.name, 0, f.type))
            else:
                arrays.append(self._column(table, key_sets, f.name, 1, f.type))
        return pa.Table.from_arrays(arrays, schema=self.schema)

    def windows(self):
        """The table, a window of runs at a time, in run order."""
        spans = [(int(s.runs.min()), int(s.runs.max())) if len(s.runs) else (0, -1)
                 for s in self.sources]
        for a in range(0, self.n_runs, WINDOW):
            b = a + WINDOW
            # the rows of the window, by the layout of the shard they come from (the same
            # columns and types): one table per layout, made in arrow, and cast once
            layouts: dict[tuple, list[pa.Table]] = {}
            for s, (lo, hi) in zip(self.sources, spans):
                if hi < a or lo >= b:
                    continue
                assert s.wins is not None
                rows = s.wins & (s.runs >= a) & (s.runs < b)
                if rows.any():
                    table = s.load(None)
                    if not rows.all():
                        table = table.filter(pa.array(rows))
                    layouts.setdefault(tuple(zip(table.schema.names, map(str, table.schema.types))),
                                       []).append(table)
            pieces = [self._piece(*_joined(tables)) for tables in layouts.values()]
            if pieces:
                piece = pa.concat_tables(pieces)
                order = piece.column(RUN).to_numpy()
                if len(order) > 1 and (np.diff(order) < 0).any():
                    piece = piece.take(pc.sort_indices(piece, [(RUN, "ascending")]))
                yield piece

    def to_parquet(self, path: Any, index: bool = False) -> None:
        """Write the table to ``path``, one row group per window."""
        import pyarrow.parquet as pq

        with pq.ParquetWriter(path, self.schema) as writer:
            for piece in self.windows():
                writer.write_table(piece)
            if self.n_runs == 0:
                writer.write_table(self.schema.empty_table())

    def to_pandas(self) -> Any:
        """The whole table as a DataFrame (for a reader of an unfinished campaign)."""
        import pandas as pd

        pieces = list(self.windows())
        table = pa.concat_tables(pieces) if pieces else self.schema.empty_table()
        frame = table.to_pandas()
        return frame if len(frame) else pd.DataFrame(columns=self.schema.names)
