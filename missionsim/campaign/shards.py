"""The shards of a campaign folder: run records packed into parquet files, with an index.

Records are first written one per file (``runs/NNNNNN.json``, :mod:`.records`); once
:data:`SHARD_RUNS` of them are on disk they are packed, in run order, into one shard
``shards/NNNNNN.parquet`` and published in three steps, each atomic:

1. the shard is written (temp file, ``fsync``, rename);
2. ``shards/index.json`` is rewritten with the shard's entry (name, rows, bytes, SHA-256, first
   and last run): **the commit**;
3. the records it holds are removed from ``runs/``.

A kill before 2 leaves a shard that the index does not name (removed on resume: its records
are still in ``runs/``); a kill between 2 and 3 leaves records that a shard also holds (removed
on resume when their digest is the shard's row's).  A shard is trusted only while its bytes are
the SHA-256 the index names, its rows are the index's count, its footer carries the
campaign's fingerprint and every row is the run it claims (index, case, replication, seed, run
id, status and error); a shard that fails is set aside whole, and its runs run again.  A file
in ``shards/`` that the index does not name (a copy, a shard of another folder) is set aside,
not counted.

A shard holds one column per record key, typed when every value of the shard is of one kind
(bool, int, float, text) and JSON text otherwise (``j:`` columns; lists of an override), and
``keys``: which summary and override keys the row's record has, so :func:`decode` gives the
records back exactly (the order of their keys included).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from missionsim.campaign import steps as steps_store
from missionsim.campaign.model import Campaign, RunList
from missionsim.campaign.records import SHARDS_DIR, STEPS_DIR
from missionsim.outputs import (
    atomic_write_file,
    atomic_write_text,
    file_digest,
    read_exactly,
)

INDEX = "index.json"
#: Records packed into one shard (10^6 runs: 1000 shards and fewer than 1000 records).
SHARD_RUNS = 1000
INDEX_KIND = "campaign-shards"
SHARD_NAME = re.compile(r"^(\d{6})\.parquet$")
#: The columns every shard has, in order; then ``o:KEY`` (overrides), ``s:KEY`` (summary) and
#: their JSON forms ``j:o:KEY``, ``j:s:KEY``.
FIXED = ("run", "run_id", "case", "replication", "seed", "status", "error", "steps", "digest",
         "keys")
_FIXED_TYPES = {"run": pa.int64(), "run_id": pa.string(), "case": pa.string(),
                "replication": pa.int64(), "seed": pa.int64(), "status": pa.string(),
                "error": pa.string(), "steps": pa.string(), "digest": pa.string(),
                "keys": pa.int32()}
_TYPES = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}


_KINDS = {bool: "bool", int: "int", float: "float", str: "str", type(None): "none"}


def kind_of(v: Any) -> str:
    """``bool``, ``int``, ``float``, ``str``, ``none`` or ``json`` (a list or a table)."""
    return _kind_of_type(type(v))


def _kind_of_type(typ: type) -> str:
    kind = _KINDS.get(typ)
    if kind is not None:
        return kind
    for t in (bool, int, float, str):  # a subclass
        if issubclass(typ, t):
            return t.__name__
    return "json"


class _Absent:
    """A key a record does not have."""


_ABSENT = _Absent()


# ---- records <-> a table ----------------------------------------------------------------------

def encode(records: Sequence[dict[str, Any]]) -> pa.Table:
    """The records (sealed, as :mod:`.records` writes them) as one table, in run order, with
    the campaign's fingerprint and the rows' key sets in its metadata."""
    records = sorted(records, key=lambda r: r["index"])
    fingerprints = {r.get("fingerprint") for r in records}
    if len(fingerprints) > 1:
        raise ValueError("records of several campaigns cannot share a shard")
    key_sets: dict[tuple[tuple[str, ...], tuple[str, ...]], int] = {}
    keys = [key_sets.setdefault((tuple(r["overrides"]), tuple(r["summary"])), len(key_sets))
            for r in records]
    columns: dict[str, pa.Array] = {
        "run": pa.array([r["index"] for r in records], pa.int64()),
        **{k: pa.array([r.get(k) for r in records], _FIXED_TYPES[k])
           for k in ("run_id", "case", "replication", "seed", "status", "error", "steps",
                     "digest")},
        "keys": pa.array(keys, pa.int32())}
    found: dict[str, set[str]] = {}  # the kinds of the values of each o: and s: key
    for ks in key_sets:  # in the order the records first have the keys
        for prefix, given in (("o", ks[0]), ("s", ks[1])):
            for name in given:
                found.setdefault(f"{prefix}:{name}", set())
    for prefix, part in (("o", "overrides"), ("s", "summary")):
        names: dict[str, None] = {}
        for ks in key_sets:
            names.update(dict.fromkeys(ks[0] if part == "overrides" else ks[1]))
        for name in names:
            values = [r[part].get(name, _ABSENT) for r in records]
            types = set(map(type, values))
            found[f"{prefix}:{name}"] = {_kind_of_type(t) for t in types if t is not _Absent}
            if _Absent in types:
                values = [None if v is _ABSENT else v for v in values]
            kinds = found[f"{prefix}:{name}"] - {"none"}
            if len(kinds) <= 1 and "json" not in kinds:
                typ = _TYPES[{"bool": bool, "int": int, "float": float, "str": str}[
                    kinds.pop()]] if kinds else pa.string()
                columns[f"{prefix}:{name}"] = pa.array(values, typ)
            else:
                columns[f"j:{prefix}:{name}"] = pa.array(
                    [None if v is None and name not in r[part] else json.dumps(v)
                     for v, r in zip(values, records)], pa.string())
    first: list[int | None] = [None] * len(key_sets)
    counts = [0] * len(key_sets)
    for r, kid in zip(records, keys):
        first[kid] = r["index"] if first[kid] is None else first[kid]  # in run order
        counts[kid] += 1
    meta = {"missionsim": json.dumps({
        "fingerprint": fingerprints.pop() if fingerprints else None,
        "key_sets": [[list(o), list(s)] for o, s in key_sets],
        "kinds": {k: sorted(v) for k, v in found.items()}, "first": first,
        "counts": counts})}
    return pa.table(columns).replace_schema_metadata(meta)


def shard_meta(table: pa.Table) -> dict[str, Any]:
    """The ``missionsim`` metadata of a shard (fingerprint, key sets); {} when it has none."""
    try:
        data = json.loads((table.schema.metadata or {})[b"missionsim"])
    except (KeyError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def column_values(table: pa.Table, prefix: str, name: str) -> list[Any] | None:
    """The values of ``o:`` or ``s:`` key ``name`` of every row (None where absent), or None
    when the table has no such column."""
    if f"{prefix}:{name}" in table.column_names:
        return table.column(f"{prefix}:{name}").to_pylist()
    if f"j:{prefix}:{name}" in table.column_names:
        return [None if v is None else json.loads(v)
                for v in table.column(f"j:{prefix}:{name}").to_pylist()]
    return None


def decode(table: pa.Table) -> list[dict[str, Any]]:
    """The records of a table made by :func:`encode`, exactly as they were sealed."""
    meta = shard_meta(table)
    key_sets = meta.get("key_sets", [])
    n = table.num_rows
    fixed = {k: table.column(k).to_pylist() for k in FIXED}
    parts: dict[tuple[str, str], list[Any] | None] = {}
    for o, s in key_sets:
        for prefix, names in (("o", o), ("s", s)):
            for name in names:
                if (prefix, name) not in parts:
                    parts[prefix, name] = column_values(table, prefix, name)
    records = []
    for i in range(n):
        o_keys, s_keys = key_sets[fixed["keys"][i]]
        overrides = {k: parts["o", k][i] for k in o_keys}  # type: ignore[index]
        summary = {k: parts["s", k][i] for k in s_keys}  # type: ignore[index]
        records.append({"index": fixed["run"][i], "run_id": fixed["run_id"][i],
                        "case": fixed["case"][i], "replication": fixed["replication"][i],
                        "seed": fixed["seed"][i], "status": fixed["status"][i],
                        "error": fixed["error"][i], "overrides": overrides,
                        "summary": summary, "steps": fixed["steps"][i],
                        "fingerprint": meta.get("fingerprint"), "digest": fixed["digest"][i]})
    return records


# ---- the index --------------------------------------------------------------------------------

class Held:
    """Per run, the shard that holds its latest row, as arrays by run index: the entry's
    ``position`` (-1: no shard holds the run) and whether the row is ``ok``; and, for the
    runs a resume with steps checks, their steps digest and travel steps (``steps``)."""

    def __init__(self, n: int = 0) -> None:
        self.position = np.full(n, -1, dtype=np.int64)
        self.ok = np.zeros(n, dtype=bool)
        self.steps: dict[int, tuple[str | None, Any]] = {}

    def grow(self, n: int) -> None:
        """Room for runs below ``n``."""
        if n > len(self.position):
            self.position = np.concatenate([self.position,
                                            np.full(n - len(self.position), -1, np.int64)])
            self.ok = np.concatenate([self.ok, np.zeros(n - len(self.ok), bool)])

    def set(self, runs: np.ndarray, position: int, ok: np.ndarray) -> None:
        """The rows ``runs`` (ok or not) of the shard at ``position``: they win."""
        if len(runs):
            self.grow(int(runs.max()) + 1)
        self.position[runs] = position
        self.ok[runs] = ok

    def __contains__(self, run: object) -> bool:
        return (isinstance(run, (int, np.integer)) and 0 <= int(run) < len(self.position)
                and bool(self.position[int(run)] >= 0))

    def __len__(self) -> int:
        return int((self.position >= 0).sum())

    def status(self, run: int) -> str:
        return "ok" if self.ok[run] else "failed"

    def drop(self, run: int) -> None:
        """``run`` is no longer held (its row did not check out)."""
        self.position[run] = -1
        self.ok[run] = False
        self.steps.pop(run, None)

    def runs(self) -> np.ndarray:
        """The runs some shard holds, in run order."""
        return np.flatnonzero(self.position >= 0)

    def statuses(self) -> HeldStatus:
        """``run -> "ok" or "failed"`` of the runs held, for :func:`.records.scan`."""
        return HeldStatus(self)


class HeldStatus(Mapping[int, str]):
    """The status of each run a shard holds (a view of :class:`Held`)."""

    def __init__(self, held: Held) -> None:
        self.held = held

    def __getitem__(self, run: int) -> str:
        if run not in self.held:
            raise KeyError(run)
        return self.held.status(run)

    def __contains__(self, run: object) -> bool:
        return run in self.held

    def __iter__(self) -> Iterator[int]:
        return (int(i) for i in self.held.runs())

    def __len__(self) -> int:
        return len(self.held)


@dataclass
class Shards:
    """What ``shards/`` holds that can be trusted: the index's entries of the shards that
    checked out, and per run the shard that holds its latest row (:class:`Held`)."""

    entries: list[dict[str, Any]] = field(default_factory=list)
    next: int = 0
    held: Held = field(default_factory=Held)
    set_aside: list[str] = field(default_factory=list)

    def done(self) -> set[int]:
        return {int(i) for i in np.flatnonzero(self.held.ok)}


def index_path(out: Path) -> Path:
    return out / SHARDS_DIR / INDEX


def write_index(out: Path, fingerprint: str, entries: list[dict[str, Any]], nxt: int) -> None:
    atomic_write_text(index_path(out), json.dumps(
        {"kind": INDEX_KIND, "format": 1, "fingerprint": fingerprint, "next": nxt,
         "shards": entries}, indent=0) + "\n")


def read_index(out: Path) -> tuple[dict[str, Any] | None, str | None]:
    """The index, or why it cannot be read as one (None, None: there is none)."""
    path = index_path(out)
    if not path.exists() and not path.is_symlink():
        return None, None
    if path.is_symlink() or not path.is_file():
        return None, "is not a file"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        return None, f"cannot be read as JSON ({e})"
    entries = data.get("shards") if isinstance(data, dict) else None
    if (not isinstance(data, dict) or data.get("kind") != INDEX_KIND
            or not isinstance(entries, list) or not isinstance(data.get("next"), int)
            or not all(isinstance(e, dict) and isinstance(e.get("name"), str)
                       and isinstance(e.get("rows"), int) and isinstance(e.get("sha256"), str)
                       and isinstance(e.get("bytes"), int) for e in entries)):
        return None, "is not a shard index"
    return data, None


def publish(out: Path, campaign: Campaign, shards: Shards, records: Sequence[dict[str, Any]],
            steps: Sequence[tuple[int, Any]] | None = None) -> dict[str, Any]:
    """Write ``records`` as the next shard and commit it in the index (steps 1 and 2 above);
    the index entry.  With ``steps`` (``(run, frame)`` of the campaign's ok runs among them),
    their steps shard is written first and named by the same entry (:mod:`.steps`).  The
    caller removes the records from ``runs/`` (step 3), and their steps files."""
    import pyarrow.parquet as pq

    table = encode(records)
    number = shards.next
    name = f"{number:06d}.parquet"
    steps_entry = None if steps is None else steps_store.write_shard(
        out, number, steps, campaign.fingerprint)
    folder = out / SHARDS_DIR
    folder.mkdir(exist_ok=True)
    digest = atomic_write_file(folder / name, lambda tmp: pq.write_table(
        table, tmp, compression="zstd"))
    runs = table.column("run").to_numpy()
    entry = {"name": name, "rows": table.num_rows, "bytes": (folder / name).stat().st_size,
             "sha256": digest, "first": int(runs[0]), "last": int(runs[-1]),
             "ok": int(sum(1 for r in records if r["status"] == "ok"))}
    if steps_entry is not None:
        entry["steps"] = steps_entry
    write_index(out, campaign.fingerprint, [*shards.entries, entry], number + 1)
    position = len(shards.entries)
    shards.entries.append(entry)
    shards.next = number + 1
    shards.held.grow(len(campaign.runs))
    shards.held.set(runs, position, table.column("status").to_numpy(zero_copy_only=False) == "ok")
    return entry


# ---- checking what is on disk -----------------------------------------------------------------

def identity_arrays(campaign: Campaign) -> dict[str, np.ndarray]:
    """The identity of every run of the campaign, by run index, as arrays."""
    runs = campaign.runs
    if isinstance(runs, RunList):
        return runs.identities()
    return {"case": np.array([s.case for s in runs], dtype=object),
            "replication": np.fromiter((s.replication for s in runs), np.int64, len(runs)),
            "seed": np.fromiter((s.seed for s in runs), np.int64, len(runs))}


#: The columns a resume reads of every shard; with --steps also :data:`STEPS_COLUMNS`
READ_COLUMNS = ("run", "case", "replication", "seed", "status", "error")
STEPS_COLUMNS = ("digest", "steps", "s:travel_steps")


def shard_problem(path: Path, entry: dict[str, Any], campaign: Campaign,
                  ids: dict[str, np.ndarray], steps: bool = False
                  ) -> tuple[str | None, pa.Table | None]:
    """Why the shard at ``path`` is not the one ``entry`` names, of this campaign, or None and
    its identity columns (and, with ``steps``, :data:`STEPS_COLUMNS`)."""
    import pyarrow.parquet as pq

    if path.is_symlink() or not path.is_file():
        return ("is missing" if not path.exists() and not path.is_symlink()
                else "is not a regular file"), None
    data = read_exactly(path, entry["bytes"])  # read once: hashed, then parsed
    if data is None or hashlib.sha256(data).hexdigest() != entry["sha256"]:
        return ("is not the shard the index names (its SHA-256 differs: changed, cut short "
                "or replaced after it was published)"), None
    try:
        parquet = pq.ParquetFile(pa.py_buffer(data))
        meta = parquet.schema_arrow
        columns = [*READ_COLUMNS, *(c for c in STEPS_COLUMNS if steps and c in meta.names)]
        table = parquet.read(columns=columns, use_threads=False)
        table = table.replace_schema_metadata(meta.metadata)
    except Exception as e:  # not parquet, unreadable
        return f"cannot be read as a shard ({type(e).__name__}: {e})", None
    if shard_meta(table).get("fingerprint") != campaign.fingerprint:
        return "belongs to another campaign (its fingerprint is not this campaign's)", None
    if table.num_rows != entry["rows"]:
        return f"holds {table.num_rows} runs, but the index says {entry['rows']}", None
    run = table.column("run").to_numpy(zero_copy_only=False)
    n = len(campaign.runs)
    if len(run) and (run.min() < 0 or run.max() >= n):
        return f"holds run {int(run.max() if run.max() >= n else run.min())}, not a run of " \
               f"this campaign (it has {n} runs)", None
    if len(np.unique(run)) != len(run):
        return "holds a run twice", None
    for key in ("case", "replication", "seed"):
        got = table.column(key).to_numpy(zero_copy_only=False)
        bad = np.flatnonzero(got != ids[key][run])
        if len(bad):
            i = int(bad[0])
            return (f"claims {key} {got[i]!r} for run {int(run[i])}, which has {key} "
                    f"{ids[key][run[i]]!r}"), None
    status = table.column("status").to_numpy(zero_copy_only=False)
    error_null = table.column("error").is_null().to_numpy(zero_copy_only=False)
    if not np.isin(status, ["ok", "failed"]).all() or ((status == "ok") != error_null).any():
        return "holds a status that is not 'ok' or 'failed', or an error that does not fit it", None
    return None, table


def scan(out: Path, campaign: Campaign, set_aside: Any, steps: bool = False) -> Shards:
    """Check the index and every shard of ``out/shards`` (``set_aside(path, why, runs)``
    moves a file away and gives the line that says so); what can be trusted.  The rows'
    digests and steps are read with ``steps`` only (:func:`row_digests` reads them later)."""
    found = Shards(held=Held(len(campaign.runs)))
    folder = out / SHARDS_DIR
    if not folder.is_dir():
        _sweep_steps(out, set(), set(), 0, set_aside, found)
        return found
    for entry in os.scandir(folder):  # the temp files of writes that were killed
        if entry.name.startswith(".") and entry.name.endswith(".tmp") and entry.is_file():
            Path(entry.path).unlink(missing_ok=True)
    index, why = read_index(out)
    if why is None and index is not None and index.get("fingerprint") != campaign.fingerprint:
        why = "belongs to another campaign (its fingerprint is not this campaign's)"
    if why is not None:
        found.set_aside.append(set_aside(index_path(out), why, None))
    entries = index["shards"] if index is not None and why is None else []
    found.next = index["next"] if index is not None and why is None else 0
    ids = identity_arrays(campaign) if entries else {}
    named: set[str] = set()
    digests: set[str] = set()
    steps_named: set[str] = set()
    steps_digests: set[str] = set()
    for entry in entries:
        path = folder / entry["name"]
        if entry["name"] in named or not SHARD_NAME.match(entry["name"]):
            found.set_aside.append(f"{index_path(out)}: names {entry['name']!r} twice or not "
                                   "as a shard; the entry is not counted")
            continue
        named.add(entry["name"])
        sub = entry.get("steps") if steps else None
        steps_path = (out / STEPS_DIR / steps_store.shard_name(int(entry["name"][:6]))
                      if sub is not None else None)
        problem, table = shard_problem(path, entry, campaign, ids, steps)
        if problem is None and sub is not None and table is not None:
            assert steps_path is not None
            problem = _steps_problem(steps_path, sub, campaign.fingerprint, table)
        if problem is not None:
            runs = entry["rows"]
            if steps_path is not None and (steps_path.exists() or steps_path.is_symlink()):
                found.set_aside.append(set_aside(steps_path, f"the steps of {path.name}, set "
                                                 "aside with it", None))
            if path.exists() or path.is_symlink():
                found.set_aside.append(set_aside(path, problem, runs))
            else:
                found.set_aside.append(f"{path}: {problem} (named by {index_path(out)}); its "
                                       f"{runs} runs run again unless runs/ holds them")
            continue
        assert table is not None
        position = len(found.entries)
        found.entries.append(entry)
        digests.add(entry["sha256"])
        if sub is not None:
            steps_named.add(sub["name"])
            steps_digests.add(sub["sha256"])
        run = table.column("run").to_numpy()
        ok = table.column("status").to_numpy(zero_copy_only=False) == "ok"
        found.held.set(run, position, ok)  # a later shard wins
        if steps and sub is None:  # steps files, checked by the digests of the rows
            none = [None] * table.num_rows
            kept, travel = (table.column(c).to_pylist() if c in table.column_names else none
                            for c in STEPS_COLUMNS[1:])
            for r, k, t in zip(run.tolist(), kept, travel):
                found.held.steps[r] = (k, t)
    found.next = max([found.next, *(int(m.group(1)) + 1 for e in found.entries
                                    if (m := SHARD_NAME.match(e["name"])))])
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        if entry.name == INDEX or entry.name in named:
            continue
        path = Path(entry.path)
        m = SHARD_NAME.match(entry.name)
        if (m and int(m.group(1)) == found.next and entry.is_file(follow_symlinks=False)
                and file_digest(path) not in digests):
            path.unlink()  # a publication that was killed before its commit: runs/ has them
            continue
        found.set_aside.append(set_aside(path, "is not a shard the index names (a copy, or a "
                                         "file of someone else's)", None))
    _sweep_steps(out, steps_named, steps_digests, found.next, set_aside, found)
    return found


def _steps_problem(path: Path, sub: Any, fingerprint: str, table: pa.Table) -> str | None:
    """Why the steps shard of a record shard (its identity columns ``table``, read with
    steps) cannot be trusted, or None."""
    if not isinstance(sub, dict) or sub.get("name") != path.name:
        return "has an index entry for its steps that does not name its steps shard"
    ok = table.column("status").to_numpy(zero_copy_only=False) == "ok"
    runs = table.column("run").to_numpy()[ok]
    if "s:travel_steps" in table.column_names:
        travel = table.column("s:travel_steps").to_numpy(zero_copy_only=False)[ok]
    elif ok.any():
        return "has ok runs without travel_steps: their steps cannot be checked"
    else:
        travel = np.zeros(0, np.int64)
    try:
        ticks = travel.astype(np.int64) + 1
    except (TypeError, ValueError):
        return "has travel_steps that are not whole numbers: its steps cannot be checked"
    return steps_store.shard_problem(path, sub, fingerprint, runs, ticks)


def _sweep_steps(out: Path, named: set[str], digests: set[str], nxt: int, set_aside: Any,
                 found: Shards) -> None:
    """The steps shards of ``steps/`` that no trusted entry names: the one a publication
    killed before its commit leaves (named as the next shard, its bytes no indexed steps
    shard's) is removed, any other is set aside and not counted."""
    folder = out / STEPS_DIR
    if folder.is_symlink() or not folder.is_dir():
        return
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        m = steps_store.STEPS_SHARD.match(entry.name)
        if m is None or entry.name in named:
            continue
        path = Path(entry.path)
        if (int(m.group(1)) == nxt and entry.is_file(follow_symlinks=False)
                and file_digest(path) not in digests):
            path.unlink()  # written before a commit that a kill prevented: its runs run again
            continue
        found.set_aside.append(set_aside(path, "is not a steps shard the index names (a copy, "
                                         "or a file of someone else's)", None))


def row_digests(out: Path, found: Shards, runs: Iterable[int],
                column: str = "digest") -> dict[int, str]:
    """The record digest (or another text ``column``) of each of ``runs`` in the shard that
    holds it."""
    import pyarrow.parquet as pq

    wanted: dict[int, set[int]] = {}
    for run in runs:
        if run in found.held:
            wanted.setdefault(int(found.held.position[run]), set()).add(run)
    digests: dict[int, str] = {}
    for position, chosen in wanted.items():
        path = out / SHARDS_DIR / found.entries[position]["name"]
        table = pq.read_table(path, columns=["run", column])
        for run, digest in zip(table.column("run").to_pylist(),
                               table.column(column).to_pylist()):
            if run in chosen:
                digests[run] = digest
    return digests


def read_sources(out: Path, entries: Iterable[dict[str, Any]]) -> Iterable[tuple[dict, Path]]:
    """Each entry with the path of its shard."""
    for entry in entries:
        yield entry, out / SHARDS_DIR / entry["name"]
