"""The per-tick steps of a campaign's runs (``--steps``): a file per run, or one per shard.

A run's steps live where its record lives:

- a run whose record is a file (``runs/NNNNNN.json``) has them in ``steps/NNNNNN.parquet``,
  whose SHA-256 the record names (``steps``; :func:`.records.steps_problem` checks it);
- a run whose record is a row of a shard published with ``--steps`` has them in that shard's
  *steps shard* ``steps/shard-NNNNNN.parquet`` (the number of ``shards/NNNNNN.parquet``): the
  steps of every ok run of the shard, in run order, one parquet file.  It is written before
  the record shard, and the shard's index entry names it (``steps``: name, rows, bytes,
  SHA-256), so one commit publishes both (:func:`.shards.publish`); a kill before it leaves two
  files the index does not name, removed on resume, and the runs run again.

Shards published before steps shards existed have no ``steps`` in their entry: their runs'
steps stay files, checked against the digest of the shard's row.  A steps shard is trusted
only while its bytes are its entry's SHA-256 and size, its footer carries the campaign's
fingerprint, its columns are the steps table's and it holds exactly the ok runs of its record
shard with one row per tick of each (:func:`shard_problem`); otherwise the record shard and
its steps shard are set aside together and their runs run again.

Every file of ``steps/`` has the same columns, so ``steps/`` stays one parquet dataset
(``pandas.read_parquet(DIR / "steps")``); :func:`read_steps` reads it in run order, each run's
steps from where its winning record is.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from missionsim.campaign.records import RUNS_DIR, SHARDS_DIR, STEPS_COLUMNS, STEPS_DIR
from missionsim.errors import MissionsimError
from missionsim.outputs import atomic_write_file, read_exactly

#: A steps shard's name: ``shard-`` and the number of the record shard it goes with.
STEPS_SHARD = re.compile(r"^shard-(\d{6})\.parquet$")
RUN_FILE = re.compile(r"^(\d{6})\.parquet$")
KIND = "campaign-steps"


def shard_name(number: int) -> str:
    return f"shard-{number:06d}.parquet"


def steps_frame(record: Any) -> Any:
    """The steps of a finished run as they are stored: ``run``, ``case``, ``replication``
    first, then the mission's steps columns."""
    frame = record.steps.copy()
    frame.insert(0, "run", record.index)
    frame.insert(1, "case", record.case)
    frame.insert(2, "replication", record.replication)
    return frame


def write_shard(out: Path, number: int, frames: Sequence[tuple[int, Any]],
                fingerprint: str) -> dict[str, Any] | None:
    """Write the steps ``(run, frame)`` as the steps shard ``number`` (atomic, ``fsync``);
    its index entry, or None when no run has steps (no file)."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not frames:
        return None
    ordered = sorted(frames, key=lambda rf: rf[0])
    table = pa.Table.from_pandas(pd.concat([f for _, f in ordered], ignore_index=True),
                                 preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"missionsim"] = json.dumps({"kind": KIND, "fingerprint": fingerprint}).encode()
    table = table.replace_schema_metadata(meta)
    folder = out / STEPS_DIR
    folder.mkdir(exist_ok=True)
    name = shard_name(number)
    digest = atomic_write_file(folder / name, lambda tmp: pq.write_table(
        table, tmp, compression="zstd"))
    return {"name": name, "rows": table.num_rows, "runs": len(ordered),
            "bytes": (folder / name).stat().st_size, "sha256": digest}


def read_run_files(out: Path, wanted: Sequence[tuple[int, str]]) -> list[tuple[int, Any]]:
    """The steps files of ``(run, SHA-256)`` as frames, for packing into a steps shard; each
    file's bytes are checked against the digest its record names (MissionsimError if not)."""
    import pandas as pd

    frames = []
    for run, digest in wanted:
        path = out / STEPS_DIR / f"{run:06d}.parquet"
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != digest:
            raise MissionsimError(f"{path}: is not the steps file its record names (changed "
                                  "while the campaign ran?); continue with --resume")
        frames.append((run, pd.read_parquet(io.BytesIO(data))))
    return frames


def shard_problem(path: Path, entry: dict[str, Any], fingerprint: str, runs: np.ndarray,
                  ticks: np.ndarray) -> str | None:
    """Why ``path`` is not the steps shard ``entry`` names, holding exactly ``runs`` (the ok
    runs of its record shard, in run order) with ``ticks`` rows each; None when it is."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not all(isinstance(entry.get(k), t) for k, t in
               (("name", str), ("rows", int), ("bytes", int), ("sha256", str))):
        return "has an index entry for its steps that is not one"
    if path.is_symlink() or not path.is_file():
        return (f"has no steps shard ({STEPS_DIR}/{entry['name']})" if not path.exists()
                and not path.is_symlink() else "has a steps shard that is not a regular file")
    data = read_exactly(path, entry["bytes"])
    if data is None or hashlib.sha256(data).hexdigest() != entry["sha256"]:
        return ("has a steps shard that is not the one the index names (its SHA-256 differs: "
                "changed, cut short or replaced after it was published)")
    try:
        parquet = pq.ParquetFile(pa.py_buffer(data))
        schema = parquet.schema_arrow
        got = parquet.read(columns=["run"], use_threads=False).column("run")
        got_runs = got.to_numpy(zero_copy_only=False)
    except Exception as e:  # not parquet, no run column
        return f"has a steps shard that cannot be read ({type(e).__name__}: {e})"
    try:
        meta = json.loads((schema.metadata or {})[b"missionsim"])
    except (KeyError, ValueError):
        meta = None
    if not isinstance(meta, dict) or meta.get("fingerprint") != fingerprint:
        return "has a steps shard of another campaign (its fingerprint is not this campaign's)"
    if list(schema.names) != STEPS_COLUMNS:
        return f"has a steps shard whose columns are not a steps table's ({schema.names[:4]}...)"
    if len(got_runs) != entry["rows"]:
        return f"has a steps shard of {len(got_runs)} rows, but the index says {entry['rows']}"
    if len(got_runs) and (np.diff(got_runs) < 0).any():
        return "has a steps shard whose runs are not in run order"
    held, counts = np.unique(got_runs, return_counts=True)
    if not np.array_equal(held, runs):
        other = np.setxor1d(held, runs)
        return (f"has a steps shard that {'holds' if other[0] in held else 'lacks'} the steps "
                f"of run {int(other[0])}, but its ok runs are {len(runs)} others")
    bad = np.flatnonzero(counts != ticks)
    if len(bad):
        i = int(bad[0])
        return (f"has a steps shard of {int(counts[i])} rows for run {int(runs[i])}, which had "
                f"{int(ticks[i])} ticks")
    return None


def read_steps(out: str | os.PathLike, index: dict[str, Any] | None,
               columns: list[str] | None = None) -> Any:
    """The steps of a campaign folder's runs in run order (ticks in order), as a DataFrame,
    each run's from where its winning record is: a steps shard the shard ``index`` names (its
    bytes its entry's SHA-256), else its steps file; None when the folder has no steps.  For a
    reader (``missionsim report``, a notebook; :func:`.store.read_steps` reads the index):
    nothing is moved, nothing is checked beyond the shards' digests (a resume checks the
    rest)."""
    import pyarrow as pa
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    out = Path(out)
    folder = out / STEPS_DIR
    if not folder.is_dir():
        return None
    entries = index["shards"] if index is not None else []
    names = [e.name for e in os.scandir(folder)]
    files = {int(m.group(1)): folder / n for n in names if (m := RUN_FILE.match(n))}
    try:
        loose = [int(n[:6]) for n in os.listdir(out / RUNS_DIR) if re.match(r"^\d{6}\.json$", n)]
    except OSError:
        loose = []
    size = max([0, *(int(e.get("last", -1)) + 1 for e in entries), *(i + 1 for i in files),
                *(i + 1 for i in loose)])
    winner = np.full(size, -1, dtype=np.int64)  # the entry whose row wins; -2: a record file
    for position, entry in enumerate(entries):
        try:
            runs = pq.read_table(out / SHARDS_DIR / entry["name"], columns=["run"]).column(
                "run").to_numpy()
        except (OSError, pa.ArrowException):
            continue
        winner[runs[(runs >= 0) & (runs < size)]] = position
    winner[loose] = -2
    stepped = np.zeros(len(entries) + 2, dtype=bool)  # by position + 2: the entries with one
    parts = []
    for position, entry in enumerate(entries):
        sub = entry.get("steps")
        if not isinstance(sub, dict) or not isinstance(sub.get("name"), str):
            continue
        data = read_exactly(folder / sub["name"], int(sub.get("bytes", -1)))
        if data is None or hashlib.sha256(data).hexdigest() != sub.get("sha256"):
            continue  # not the steps shard the index names: its runs have no steps here
        stepped[position + 2] = True
        table = pq.read_table(pa.BufferReader(data), columns=columns)
        run = pq.read_table(pa.BufferReader(data), columns=["run"]).column("run").to_numpy()
        parts.append(table.filter(pa.array(winner[run] == position)))
    chosen = [files[i] for i in sorted(files) if not stepped[winner[i] + 2]]
    try:
        if chosen:
            parts.append(ds.dataset([str(p) for p in chosen], format="parquet").to_table(
                columns=columns))
    except (OSError, pa.ArrowException) as e:
        raise MissionsimError(f"{folder}: cannot read its steps files as parquet "
                              f"({type(e).__name__}: {e}); a campaign rewrites them with "
                              "--resume") from None
    if not parts:
        return None
    table = pa.concat_tables(parts, promote_options="default")
    return table.sort_by("run").to_pandas()  # a stable sort: the ticks stay in order
