"""The run records of a campaign folder, checked before they are trusted.

A record (``runs/NNNNNN.json``) is sealed when it is written: it carries the campaign's
fingerprint and a SHA-256 digest of its own content.  Before a resume counts a record as done
it checks it against the run it claims to be: its file name, index and identity (case,
replication, seed, run id), its keys and their types, the campaign it belongs to, its digest,
and (with ``--steps``) the steps file of the run: readable parquet, the steps columns, one row
per health tick of the run's summary, the run's index in its ``run`` column, and the SHA-256
its record names (``steps``).  A record that fails is set aside (moved to ``set-aside/``) and
its run runs again; a file that is no run's record (a stray, a symbolic link) is set aside and
not counted.  Setting aside moves an entry within the campaign folder, a link as a link: no
link is followed out of the folder.
"""

from __future__ import annotations

import hashlib
import json
import numbers
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from missionsim.campaign.model import Campaign, RunSpec
from missionsim.health.calibration import SUMMARY_KEYS as CALIBRATION_KEYS
from missionsim.kernel.mission import SUMMARY_SCALARS
from missionsim.kernel.records import STEP_COLUMNS
from missionsim.outputs import file_digest
from missionsim.params import INT64_MAX, INT64_MIN

RUNS_DIR = "runs"
SHARDS_DIR = "shards"
STEPS_DIR = "steps"
SET_ASIDE_DIR = "set-aside"
#: The keys of a record; a reader also takes records of earlier formats, which had only the
#: first :data:`READER_KEYS` (format 1: no seal; format 2: no ``steps``).
RECORD_KEYS = ("index", "run_id", "case", "replication", "seed", "status", "error", "overrides",
               "summary", "steps", "fingerprint", "digest")
READER_KEYS = RECORD_KEYS[:9]
STEPS_COLUMNS = ["run", "case", "replication", *STEP_COLUMNS]
_RECORD = re.compile(r"^(\d+)\.json$")
_STEPS = re.compile(r"^(\d+)\.parquet$")
_STEPS_SHARD = re.compile(r"^shard-\d{6}\.parquet$")
#: summary entries that are text and whole numbers; every other built-in one is a number
_TEXT = {"name", "outcome"}
_WHOLE = {"seed", "travel_steps", "replans", "infeasible_replans", "map_draws"}
#: summary entries added since: a record made before them has none (NaN in runs.parquet) and
#: is kept on resume
_LATER = set(CALIBRATION_KEYS)


def digest(record: dict[str, Any]) -> str:
    """The SHA-256 of a record's content (without its ``digest``), key order aside."""
    body = {k: v for k, v in record.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def seal(record: dict[str, Any], fingerprint: str) -> dict[str, Any]:
    """The record with the campaign's fingerprint and its digest, as it is written."""
    sealed = {**record, "fingerprint": fingerprint}
    sealed["digest"] = digest(sealed)
    return sealed


def _number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _whole(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def summary_problem(summary: dict[str, Any]) -> str | None:
    """Why an ``ok`` record's summary is not a mission summary, or None."""
    for key in SUMMARY_SCALARS:
        if key not in summary:
            if key in _LATER:
                continue
            return f"its summary has no {key!r}"
        v = summary[key]
        ok = (isinstance(v, str) if key in _TEXT else _whole(v) if key in _WHOLE
              else _number(v))
        if not ok:
            kind = "text" if key in _TEXT else "a whole number" if key in _WHOLE else "a number"
            return f"its summary's {key!r} is {v!r}, not {kind}"
    for key, v in summary.items():  # observer columns: scalars
        if not (v is None or isinstance(v, (str, bool, int, float))):
            return f"its summary's {key!r} is a {type(v).__name__}, not a scalar"
        if isinstance(v, int) and not isinstance(v, bool) and not INT64_MIN <= v <= INT64_MAX:
            return f"its summary's {key!r} is {v}, beyond a 64-bit integer"
    return None


def record_problem(data: Any, index: int, spec: RunSpec | None = None,
                   fingerprint: str | None = None) -> str | None:
    """Why ``data`` (read from ``runs/{index:06d}.json``) is not the record of run ``index``
    (of ``spec``, of the campaign with ``fingerprint``, when given), or None."""
    if not isinstance(data, dict):
        what = "null" if data is None else f"a JSON {type(data).__name__}"
        return f"holds {what}, not a run record"
    required = RECORD_KEYS if spec is not None else READER_KEYS
    missing = [k for k in required if k not in data]
    if missing:
        return f"has no {missing[0]!r}: not a whole run record"
    unknown = sorted(set(data) - set(RECORD_KEYS))
    if unknown:
        return f"has an unknown key {unknown[0]!r}"
    if not _whole(data["index"]) or data["index"] != index:
        return f"claims to be run {data['index']!r}, but its file is run {index}'s"
    if spec is not None:
        for key in ("case", "replication", "seed", "run_id"):
            want, got = getattr(spec, key), data[key]
            if got != want or type(got) is not type(want):
                return f"claims {key} {got!r}, but run {index} has {key} {want!r}"
    else:
        for key, kind in (("case", str), ("run_id", str)):
            if not isinstance(data[key], kind):
                return f"its {key} is {data[key]!r}, not text"
        for key in ("replication", "seed"):
            if not _whole(data[key]):
                return f"its {key} is {data[key]!r}, not a whole number"
    status, error = data["status"], data["error"]
    if status not in ("ok", "failed"):
        return f"its status is {status!r}, not 'ok' or 'failed'"
    if (status == "ok") != (error is None) or not (error is None or isinstance(error, str)):
        return f"its error {error!r} does not fit its status {status!r}"
    if not isinstance(data["overrides"], dict):
        return f"its overrides are {data['overrides']!r}, not a table"
    if spec is not None and set(data["overrides"]) != set(spec.overrides):
        return (f"overrides {sorted(data['overrides'])}, but run {index} overrides "
                f"{sorted(spec.overrides)}")
    if not isinstance(data["summary"], dict):
        return f"its summary is {data['summary']!r}, not a table"
    if not (data.get("steps") is None or isinstance(data.get("steps"), str)):
        return f"its steps digest is {data['steps']!r}, not text"
    if status == "ok":
        problem = summary_problem(data["summary"])
        if problem:
            return problem
    if fingerprint is not None and data.get("fingerprint") != fingerprint:
        return "belongs to another campaign (its fingerprint is not this campaign's)"
    if "digest" in data and data["digest"] != digest(data):
        return "was changed after it was written (its digest does not match its content)"
    return None


def steps_problem(path: Path, index: int, record: dict[str, Any]) -> str | None:
    """Why ``path`` is not the whole steps file of the ``ok`` run ``record``, or None."""
    import pyarrow.parquet as pq

    if path.is_symlink() or not path.is_file():
        return f"has no steps file ({STEPS_DIR}/{path.name})"
    try:
        meta = pq.read_metadata(path)
    except Exception as e:  # truncated, not parquet, unreadable
        return f"has a steps file that cannot be read ({type(e).__name__}: {e})"
    names = list(meta.schema.names)
    if names != STEPS_COLUMNS:
        return f"has a steps file whose columns are not a steps table's ({names[:4]}...)"
    ticks = record["summary"]["travel_steps"] + 1
    if meta.num_rows != ticks:
        return f"has a steps file of {meta.num_rows} rows, but the run had {ticks} ticks"
    for g in range(meta.num_row_groups):
        stats = meta.row_group(g).column(0).statistics
        if stats is not None and stats.has_min_max and not stats.min == stats.max == index:
            return f"has a steps file of another run (run {stats.min})"
    if not isinstance(record.get("steps"), str):
        return "names no digest of its steps file"
    try:
        if file_digest(path) != record["steps"]:
            return ("has a steps file that is not the one it was written with (its SHA-256 "
                    "differs from the record's)")
    except OSError as e:
        return f"has a steps file that cannot be read ({e.strerror or e})"
    return None


@dataclass
class Scan:
    """What a campaign folder's ``runs/`` (and ``steps/``) hold: the records to keep, by run
    index, and one line for each file set aside."""

    records: dict[int, dict[str, Any]] = field(default_factory=dict)
    set_aside: list[str] = field(default_factory=list)


def scan(out: Path, campaign: Campaign, steps: bool,
         held: Mapping[int, str] | None = None) -> Scan:
    """Check every file of ``out/runs`` (and ``out/steps``); set aside what fails.

    The temp file of a write that was killed is removed, and so is the steps file of a run
    that has no record (written just before a kill: the record is the commit).  ``held``: the
    status of the runs whose record a shard holds (:mod:`.shards`): their steps files stay.
    """
    held = held or {}
    found = Scan()
    n = len(campaign.runs)
    runs_dir, steps_dir = out / RUNS_DIR, out / STEPS_DIR
    for path in _entries(runs_dir):
        m = _RECORD.match(path.name)
        if path.is_symlink():
            found.set_aside.append(_set_aside(out, path, "a symbolic link, not a run record"))
            continue
        if m is None or path.name != f"{int(m.group(1)):06d}.json":
            found.set_aside.append(_set_aside(out, path, "not named like a run record"))
            continue
        index = int(m.group(1))
        if index >= n:
            found.set_aside.append(_set_aside(out, path, f"no run {index} in this campaign "
                                              f"(it has {n} runs)"))
            continue
        data, problem = _read(path)
        if problem is None:
            problem = record_problem(data, index, campaign.runs[index], campaign.fingerprint)
        steps_file = steps_dir / f"{index:06d}.parquet"
        if problem is None and steps and data["status"] == "ok":
            problem = steps_problem(steps_file, index, data)
        if problem is not None:
            if steps_file.exists():
                _set_aside(out, steps_file, "")
            found.set_aside.append(_set_aside(out, path, problem, rerun=index))
            continue
        found.records[index] = data
    for path in _entries(steps_dir):
        if _STEPS_SHARD.match(path.name):
            continue  # a steps shard: checked with its shard (:mod:`.shards`)
        m = _STEPS.match(path.name)
        index = int(m.group(1)) if m else -1
        if (m is None or path.name != f"{index:06d}.parquet" or index >= n or path.is_dir()
                or path.is_symlink()):
            found.set_aside.append(_set_aside(out, path, "not the steps file of a run of this "
                                              "campaign"))
        elif index not in found.records and index not in held:
            path.unlink()  # uncommitted: its run runs again and writes it anew
        elif (found.records[index]["status"] if index in found.records
              else held[index]) != "ok" or not steps:
            found.set_aside.append(_set_aside(out, path, f"run {index} has no steps to keep"))
    return found


def _entries(folder: Path) -> list[Path]:
    """The entries of ``folder`` by name, without the temp files of killed writes (removed)."""
    if not folder.is_dir():
        return []
    entries = []
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        path = Path(entry.path)
        if entry.name.startswith(".") and entry.name.endswith(".tmp") and entry.is_file():
            path.unlink(missing_ok=True)
        else:
            entries.append(path)
    return entries


def _read(path: Path) -> tuple[Any, str | None]:
    """The JSON content of ``path``, or why it cannot be read as JSON."""
    if path.is_dir():
        return None, "is a folder, not a run record"
    try:
        return json.loads(path.read_text(encoding="utf-8")), None
    except OSError as e:
        return None, f"cannot be read ({e.strerror or e})"
    except ValueError as e:  # not UTF-8, not JSON, half a file
        return None, f"is not JSON ({e})"


def _set_aside(out: Path, path: Path, why: str, rerun: int | None = None,
               then: str | None = None) -> str:
    """Move ``path`` into ``out/set-aside/<its folder>/`` (never over an earlier one); the
    line that says so."""
    rel = path.relative_to(out)
    target_dir = out / SET_ASIDE_DIR / rel.parent
    for folder in (out / SET_ASIDE_DIR, target_dir):
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            from missionsim.errors import MissionsimError

            raise MissionsimError(f"{folder}: is a link or a file, not a folder of the "
                                  "campaign's; files are set aside only inside the campaign "
                                  "folder: move it away and resume")
    target_dir.mkdir(parents=True, exist_ok=True)
    target = target_dir / path.name
    k = 1
    while target.exists() or target.is_symlink():
        target = target_dir / f"{path.name}.{k}"
        k += 1
    os.replace(path, target)
    if then is None:
        then = f"; run {rerun} runs again" if rerun is not None else ", not counted"
    return f"{path}: {why}; set aside in {target}{then}"


def read_records(out: str | os.PathLike) -> dict[int, dict[str, Any]]:
    """Every whole run record under ``out/runs/``, by run index (a record that is not one is
    skipped; nothing is moved: for a reader such as ``missionsim report``)."""
    records: dict[int, dict[str, Any]] = {}
    runs_dir = Path(out) / RUNS_DIR
    if not runs_dir.is_dir():
        return records
    for entry in os.scandir(runs_dir):
        m = _RECORD.match(entry.name)
        if not m or entry.name != f"{int(m.group(1)):06d}.json":
            continue
        data, problem = _read(Path(entry.path))
        if problem is None and record_problem(data, int(m.group(1))) is None:
            records[int(m.group(1))] = data
    return records
