"""The result store of a campaign folder: one sealed, atomic file per finished run, a manifest,
the folder's lock, resume and force, and the assembled ``runs.parquet``.

Layout of ``DIR``::

    .missionsim.json   written first: missionsim made this folder for a campaign (so --force
                       may clear it even when its start never wrote campaign.json)
    campaign.json      manifest: what campaign made the folder (kind, fingerprint, input hashes,
                       the code it runs)
    campaign.toml      a copy of the campaign file, scenario.toml a copy of the base scenario
    runs/000042.json   one record per finished run, written atomically (temp file + rename)
    shards/000003.parquet  records packed a thousand at a time, and shards/index.json, their
                       index (see .shards): runs/ holds the records not packed yet
    steps/000042.parquet  per-tick steps of the run (with --steps) while its record is a file;
                       steps/shard-000003.parquet those of shard 3's ok runs, named by its
                       index entry (see .steps): together one parquet dataset
    runs.parquet       every run, in run order (assembled at the end)
    summary.csv        per-case statistics
    set-aside/         records and steps files a resume did not trust (see .records)
    .missionsim.lock   while a campaign writes the folder (see missionsim.lock)

A run is done once its record (a file, or a row of a shard the index names) exists and checks
out (:mod:`.records`, :mod:`.shards`); a campaign killed
at any point (SIGKILL included) leaves whole records only, and ``--resume`` runs what is
missing (and retries failed runs).  ``--force`` clears only a folder that missionsim made for a
campaign (its ``campaign.json`` or ``.missionsim.json``), never a file the campaign reads, and
of the folder only what missionsim writes there (:func:`clear_owned`).  No symbolic link is
ever followed out of the folder: a ``runs/``, ``steps/`` or ``set-aside/`` that is a link is
refused on resume and unlinked (not followed) by ``--force``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pandas as pd

from missionsim import plugins
from missionsim.campaign import shards as shard_store
from missionsim.campaign import steps as steps_store
from missionsim.campaign.code import changed_code
from missionsim.campaign.expansion import build_scenario, one_per_component_choice
from missionsim.campaign.inputs import changed_inputs
from missionsim.campaign.model import Campaign, RunSpec
from missionsim.campaign.records import (
    RUNS_DIR,
    SET_ASIDE_DIR,
    SHARDS_DIR,
    STEPS_DIR,
    _set_aside,
    read_records,
    record_problem,
    scan,
    seal,
    steps_problem,
)
from missionsim.campaign.table import SUMMARY_SCALARS, runs_frame
from missionsim.campaign.worker import RunRecord
from missionsim.columns import IDENTITY as IDENTITY_COLUMNS
from missionsim.columns import RUN
from missionsim.errors import MissionsimError, ResultError, option
from missionsim.lock import LOCK_NAME, FolderLock
from missionsim.outputs import (
    CAMPAIGN_MARKER,
    atomic_write_file,
    atomic_write_parquet,
    atomic_write_text,
    entered_files,
    file_digest,
    is_own_page,
    json_default,
)
from missionsim.provenance import chosen_components, provenance

__all__ = ["MANIFEST", "OWNED", "RUNS_DIR", "RUNS_TABLE", "SHARDS_DIR", "STEPS_DIR", "SUMMARY_CSV",
           "SUMMARY_SCALARS", "RunStore", "read_manifest", "read_records", "read_runs",
           "read_steps", "runs_frame"]

MANIFEST = "campaign.json"
RUNS_TABLE = "runs.parquet"
SUMMARY_CSV = "summary.csv"
KIND = "campaign"
FORMAT = 4
#: The formats a resume continues: 3 (records only, no shards) is upgraded as it resumes
RESUMABLE = (3, 4)
#: Written before anything else of a campaign's start (see the layout above).
MARKER = CAMPAIGN_MARKER
#: The longest a finished run's record waits in memory in a campaign of more runs than a shard
#: holds (:meth:`RunStore.write`); a kill loses at most these seconds of runs, which run again.
FLUSH_SECONDS = 5.0
#: The fewest records written as a shard of their own when they have waited FLUSH_SECONDS
#: (fewer go a file each); a campaign of 10^6 runs has at most 10^4 shards.
MIN_SHARD = 100
#: Record files written at once (each its temp file, ``fsync`` and rename, in a thread of the
#: store): concurrent fsyncs share the disk's journal commits, where one after the other each
#: waits for its own (~4-20 ms on this machine: a file per run bounded a campaign to ~60 runs
#: a second; docs/design.md, "Record files written by threads")
RECORD_WRITERS = 4
#: The most record files in the store's threads at once: a record waits for the oldest beyond
#: it (so a SIGKILL loses at most these finished runs, which run again on resume)
RECORDS_IN_FLIGHT = 16
#: The names a copied map file takes in a campaign folder.
ARCHIVED_MAPS = ("map.csv", "map.tif", "map.tiff")
#: Everything a campaign writes into its folder; ``--force`` removes these and nothing else.
OWNED = (MARKER, MANIFEST, "campaign.toml", "scenario.toml", *ARCHIVED_MAPS, RUNS_DIR, STEPS_DIR,
         SHARDS_DIR, RUNS_TABLE, SUMMARY_CSV, "figures", "index.html", "paired.csv", SET_ASIDE_DIR)
#: What a resume writes (the copies of the inputs stay as the campaign's start wrote them).
RESUME_WRITES = (RUNS_DIR, STEPS_DIR, SHARDS_DIR, RUNS_TABLE, SUMMARY_CSV, SET_ASIDE_DIR)
IDENTITY = list(IDENTITY_COLUMNS)


def archive_inputs(campaign: Campaign, out: Path) -> None:
    """Copies of the campaign's inputs that re-run as they are: ``scenario.toml``, the base
    scenario as it ran (resolved, ``--set`` overrides included) with its map file copied beside
    it as ``map.<ext>``, and ``campaign.toml``, the campaign file naming ``scenario.toml``."""
    import tomllib

    from missionsim.tomlwrite import dumps

    base = campaign.base.to_dict()
    if campaign.base.map.file is not None:
        name = "map" + Path(campaign.base.map.file).suffix.lower()
        source = campaign.base.map.file
        def copy(tmp: str) -> None:
            shutil.copyfile(source, tmp)

        atomic_write_file(out / name, copy)
        base["map"]["file"] = name
    atomic_write_text(out / "scenario.toml", dumps(base, header=(
        f"The base scenario of campaign {campaign.name} as it ran, resolved from\n"
        f"{campaign.scenario_file}; campaign.toml beside it names this copy, so the two "
        "re-run as they are.")))
    # utf-8-sig: a byte-order mark, which the campaign's reader accepts, is dropped here too
    text = Path(campaign.file).read_text(encoding="utf-8-sig")
    archived = _SCENARIO_LINE.sub(lambda m: f'{m.group(1)}"scenario.toml"', text, count=1)
    try:
        expected = {**tomllib.loads(text), "scenario": "scenario.toml"}
        same = tomllib.loads(archived) == expected
    except tomllib.TOMLDecodeError:
        same = False
    atomic_write_text(out / "campaign.toml", archived if same else text)


#: The top-level ``scenario = "..."`` line of a campaign file (before its first table).
_SCENARIO_LINE = re.compile(r"""^(\s*scenario\s*=\s*)("(?:[^"\\]|\\.)*"|'[^']*')""", re.M)


def is_campaign_manifest(data: Any) -> bool:
    """Whether parsed ``campaign.json`` content is a missionsim campaign manifest (this
    format, or format 1, which had no ``kind``)."""
    if not isinstance(data, dict):
        return False
    return data.get("kind") == KIND or (data.get("format") == 1 and "fingerprint" in data
                                        and "runs" in data)


class RunStore:
    """The folder of one campaign, locked while it is open."""

    def __init__(self, out: Path, campaign: Campaign, steps: bool) -> None:
        self.out = out
        self.campaign = campaign
        self.steps = steps
        self.runs_dir = out / RUNS_DIR
        self.steps_dir = out / STEPS_DIR
        self.lock: FolderLock | None = None
        #: the records of runs/ (not packed in a shard yet), by run index, and one line per
        #: file set aside
        self.found: dict[int, dict[str, Any]] = {}
        #: the shards that checked out and the runs they hold
        self.shards = shard_store.Shards()
        #: records (and their steps frames) not on disk yet (see :meth:`write`), since when
        #: the first waits
        self.waiting: list[tuple[dict[str, Any], Any]] = []
        self.waiting_since = 0.0
        #: the record files being written (:meth:`_write_record`), and the threads that do it
        self._writes: list[Future] = []
        self._writer: ThreadPoolExecutor | None = None
        self.set_aside: list[str] = []
        #: other lines a resume says (the [report] settings it took from the campaign file)
        self.notes: list[str] = []

    # ---- opening ------------------------------------------------------------------------------

    @classmethod
    def open(cls, out: str | os.PathLike, campaign: Campaign, *, resume: bool = False,
             force: bool = False, steps: bool | None = None,
             what: str = "missionsim campaign") -> RunStore:
        """Lock ``out`` and create it, or reopen it with ``resume``, or clear it with ``force``.

        An existing non-empty folder is never overwritten without one of the two; ``force``
        clears only a campaign folder.  Close the store (or use it as a context manager) to
        let go of the lock.
        """
        out = Path(out)
        cls.check(out, campaign, resume=resume, force=force, steps=steps)
        lock = FolderLock.acquire(out, what)
        try:
            cls.check(out, campaign, resume=resume, force=force, steps=steps)  # now it is ours
            if resume and (out / MANIFEST).is_file():
                store = cls._reopen(out, campaign)
            else:
                clear_owned(out)
                store = cls(out, campaign, bool(steps))
                store._create()
        except BaseException:
            lock.release()
            raise
        store.lock = lock
        return store

    def close(self, quiet: bool = False) -> None:
        """Write the records waiting in memory (Ctrl-C, SIGTERM, an error: the runs finished
        so far stay; ``quiet``: a failure to is not raised over the error in flight) and let
        go of the lock."""
        if self.lock is not None:
            try:
                self.flush()
                self.settle()
            except OSError:
                if not quiet:
                    raise
            finally:
                try:
                    self.settle(quiet=True)  # no write goes on once the lock is let go
                finally:
                    if self._writer is not None:
                        self._writer.shutdown()
                        self._writer = None
                    self.lock.release()
                    self.lock = None

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(quiet=exc is not None)

    @staticmethod
    def check(out: Path, campaign: Campaign, *, resume: bool = False, force: bool = False,
              steps: bool | None = None) -> bool:
        """Raise the MissionsimError that :meth:`open` would raise, change nothing; return
        whether the store will keep steps (a resumed campaign keeps its own choice)."""
        if resume and force:
            raise MissionsimError(f"{option('resume')} and {option('force')} exclude each other")
        if out.exists() and not out.is_dir():
            raise MissionsimError(f"{out}: exists and is not a folder; choose another {option('out')}")
        manifest = out / MANIFEST
        unfinished = (f"{out}: {option('resume')}: its {MANIFEST} is missing or cannot be read (a "
                      f"start that did not finish?); start over with {option('force')}")
        if resume and manifest.is_file():
            try:
                found = read_manifest(out)
            except MissionsimError:
                if (out / MARKER).is_file():
                    raise MissionsimError(unfinished) from None
                raise
            _check_same_campaign(out, found, campaign)
            if steps and not found.get("steps"):
                raise MissionsimError(f"{out}: {option('resume')} {option('steps')}: the campaign was started "
                                      f"without {option('steps')}; start over with {option('force')} to record steps")
            _check_inputs_outside(out, campaign, RESUME_WRITES)
            return bool(found.get("steps"))
        entries = sorted(e.name for e in out.iterdir() if e.name != LOCK_NAME) \
            if out.is_dir() else []
        if entries:
            ours = _holds_campaign_manifest(out) or (out / MARKER).is_file()
            if resume and ours:
                raise MissionsimError(unfinished)
            if resume:
                raise MissionsimError(f"{out}: {option('resume')}: not a campaign folder (no {MANIFEST})")
            if not force:
                raise MissionsimError(f"{out}: exists; continue it with {option('resume')} or start over "
                                      f"with {option('force')}")
            if not ours:
                raise MissionsimError(f"{out}: {option('force')} clears only a campaign folder, and this "
                                      f"one has no campaign manifest ({MANIFEST}) but holds "
                                      f"{entries[0]!r}; choose another {option('out')}")
        _check_inputs_outside(out, campaign, OWNED)
        return bool(steps)

    def _create(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.out / MARKER, json.dumps(
            {"kind": KIND, "format": FORMAT, "writes": list(OWNED)}) + "\n")
        self.runs_dir.mkdir(exist_ok=True)
        if self.steps:
            self.steps_dir.mkdir(exist_ok=True)
        c = self.campaign
        archive_inputs(c, self.out)
        manifest = {
            "kind": KIND, "format": FORMAT, "name": c.name, "campaign_file": str(c.file),
            "scenario_file": str(c.scenario_file), "fingerprint": c.fingerprint,
            "inputs": c.input_hashes, "code": c.code,
            "runs": len(c.runs), "steps": self.steps, "override_keys": c.override_keys,
            "group_keys": c.group_keys, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "base": c.base.to_dict(), "maps": c.maps, "sweep_axes": c.axes,
            "report": c.report.to_dict(),
            "cases": [{"name": case.name, "overrides": case.overrides} for case in c.cases],
            "sweep": c.sweep, "linked": c.linked, "replications": c.replications,
            "design": c.design_manifest(),
            "set": c.settings,  # the --set assignments, campaign and base scenario keys alike
            "metrics": plugins.plugin_metrics(),  # what the plugins' metrics are, for a report
            "provenance": provenance(chosen_components(
                build_scenario(c.base, spec) for spec in one_per_component_choice(c.runs))),
        }
        atomic_write_text(self.out / MANIFEST, json.dumps(manifest, indent=2,
                                                          default=json_default) + "\n")

    @classmethod
    def _reopen(cls, out: Path, campaign: Campaign) -> RunStore:
        manifest = read_manifest(out)
        store = cls(out, campaign, bool(manifest.get("steps")))
        for folder in [store.runs_dir, store.steps_dir, out / SHARDS_DIR, out / SET_ASIDE_DIR]:
            if folder.is_symlink():
                raise MissionsimError(f"{folder}: is a symbolic link; a campaign keeps its "
                                      f"{folder.name} in a folder of its own and never follows "
                                      f"a link out of it: remove the link and resume, or start "
                                      f"over with {option('force')} (which removes the link only)")
        if (out / SHARDS_DIR).exists() and not (out / SHARDS_DIR).is_dir():
            raise MissionsimError(f"{out / SHARDS_DIR}: is not a folder, and a campaign keeps "
                                  f"its shards there; move it away and resume, or start over "
                                  f"with {option('force')}")
        for folder in [store.runs_dir, *([store.steps_dir] if store.steps else [])]:
            if folder.exists() and not folder.is_dir():
                raise MissionsimError(f"{folder}: is not a folder, and a campaign keeps its "
                                      f"{folder.name} there; move it away and resume, or start "
                                      f"over with {option('force')}")
            folder.mkdir(exist_ok=True)
        store.shards = shard_store.scan(out, campaign, lambda path, why, runs: _set_aside(
            out, path, why, then=None if runs is None else f"; its {runs} runs run again"),
            store.steps)
        found = scan(out, campaign, store.steps, store.shards.held.statuses())
        store.found, store.set_aside = found.records, store.shards.set_aside + found.set_aside
        packed = shard_store.row_digests(out, store.shards, found.records)
        for index in [i for i, r in found.records.items()
                      if i in packed and packed[i] == r.get("digest")]:
            # packed and committed by a publication killed before it removed the record
            (store.runs_dir / f"{index:06d}.json").unlink(missing_ok=True)
            del store.found[index]
        if store.steps:
            store._check_packed_steps()
        if manifest.get("format") != FORMAT:  # format 3: records only; from now on, shards
            manifest["format"] = FORMAT
            atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=2,
                                                         default=json_default) + "\n")
            _mark_writes(out)
        while len(store.found) >= shard_store.SHARD_RUNS:
            store._pack()
        report = json.loads(json.dumps(campaign.report.to_dict(), default=json_default))
        if manifest.get("report") != report:  # settings of the report, not of the runs
            manifest["report"] = report
            atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=2,
                                                         default=json_default) + "\n")
            store.notes.append(f"{out / MANIFEST}: [report] changed since the campaign was "
                               "started; the report uses the new settings (they change no run)")
        return store

    # ---- runs ---------------------------------------------------------------------------------

    def pending(self) -> tuple[list[RunSpec], int]:
        """The runs still to do (missing, failed or set aside) and how many are done and ok."""
        runs = self.campaign.runs
        held = self.shards.held
        held.grow(len(runs))
        done = held.ok[:len(runs)].copy()
        for i, r in self.found.items():  # a record of runs/ wins over a shard's row
            done[i] = r.get("status") == "ok"
        return [runs[int(i)] for i in np.flatnonzero(~done)], int(done.sum())

    def _check_packed_steps(self) -> None:
        """The steps of every ok run a shard holds (as :func:`records.scan` checks those of
        runs/): a shard with a steps shard had it checked with it (:func:`shards.scan`), and
        a steps file left beside it by a packing killed before it removed the file goes (it
        is the file the shard's row names; any other is set aside); the runs of a shard
        published before steps shards have steps files, checked by their rows' digests.  A
        run whose steps fail runs again."""
        held = self.shards.held
        stepped = np.array([e.get("steps") is not None for e in self.shards.entries] + [False])
        in_shard = stepped[held.position] & (held.position >= 0)  # position -1: the False
        loose = [i for i in _steps_files(self.steps_dir)
                 if i < len(in_shard) and in_shard[i] and i not in self.found]
        named = shard_store.row_digests(self.out, self.shards, loose, "steps")
        for index in loose:
            path = self.steps_dir / f"{index:06d}.parquet"
            if named.get(index) is not None and file_digest(path) == named[index]:
                path.unlink()  # packed into the steps shard, then a kill before step 3 ended
            else:
                self.set_aside.append(_set_aside(self.out, path, f"run {index}'s steps are in "
                                                 "its steps shard"))
        for index in np.flatnonzero(held.ok & ~in_shard).tolist():
            if index in self.found:
                continue
            digest, travel = held.steps.get(index, (None, None))
            path = self.steps_dir / f"{index:06d}.parquet"
            problem = steps_problem(path, index, {"summary": {"travel_steps": travel},
                                                  "steps": digest})
            if problem is not None:
                held.drop(index)
                where = f"{self.out / SHARDS_DIR}: run {index}"
                if path.exists() or path.is_symlink():
                    self.set_aside.append(_set_aside(self.out, path, f"{where} {problem}",
                                                     rerun=index))
                else:
                    self.set_aside.append(f"{where} {problem}; run {index} runs again")

    def _pack(self) -> None:
        """Pack the first :data:`shards.SHARD_RUNS` records of runs/ into a shard (and their
        steps files into its steps shard), publish it, then remove them from runs/ (each
        record before its steps file: a kill between leaves a steps file a resume removes)."""
        self.settle()  # the files it removes are on disk
        chosen = sorted(self.found)[:shard_store.SHARD_RUNS]
        records = [self.found[i] for i in chosen]
        steps = None
        if self.steps:
            steps = steps_store.read_run_files(self.out, [
                (r["index"], r["steps"]) for r in records
                if r["status"] == "ok" and isinstance(r.get("steps"), str)])
        shard_store.publish(self.out, self.campaign, self.shards, records, steps)
        for index in chosen:
            (self.runs_dir / f"{index:06d}.json").unlink(missing_ok=True)
            if self.steps:
                (self.steps_dir / f"{index:06d}.parquet").unlink(missing_ok=True)
            del self.found[index]

    def write(self, record: RunRecord) -> None:
        """Store one finished run: its steps first (if kept), then its record (the commit).
        In a campaign of more runs than a shard holds, both wait in memory (:meth:`flush`)."""
        frame = None
        if self.steps and record.steps is not None:
            frame = steps_store.steps_frame(record)
        data = json.loads(json.dumps(record.to_json(), default=json_default))
        if len(self.campaign.runs) <= shard_store.SHARD_RUNS:
            self._write_record(data, frame)
            return
        # a campaign of more runs than a shard holds: its records wait in memory until a
        # shard's worth is there, or until the first of them has waited FLUSH_SECONDS (or
        # the campaign ends)
        if not self.waiting:
            self.waiting_since = time.monotonic()
        self.waiting.append((data, frame))
        if (len(self.waiting) >= shard_store.SHARD_RUNS
                or time.monotonic() - self.waiting_since >= FLUSH_SECONDS):
            self.flush()

    def flush(self) -> None:
        """Write the records waiting in memory (see :meth:`write`): as one shard (with their
        steps as its steps shard) when there are at least :data:`MIN_SHARD` of them, else a
        file each, with a steps file each (packed later)."""
        waiting, self.waiting = self.waiting, []
        if len(waiting) >= min(MIN_SHARD, shard_store.SHARD_RUNS):
            fingerprint = self.campaign.fingerprint
            sealed = [seal({**data, "steps": None}, fingerprint) for data, _ in waiting]
            steps = [(data["index"], frame) for data, frame in waiting if frame is not None]
            shard_store.publish(self.out, self.campaign, self.shards, sealed,
                                steps if self.steps else None)
            return
        for data, frame in waiting:
            self._write_record(data, frame)

    def _write_record(self, data: dict[str, Any], frame: Any) -> None:
        """Write a record file (atomic, as ever) in one of the store's threads: the next
        record need not wait for this one's fsync.  Its steps file, which the record names by
        digest, is written first, here.  An error of an earlier write is raised here, or by
        :meth:`settle`."""
        steps_digest = None
        if frame is not None:
            steps_digest = atomic_write_parquet(frame,
                                                self.steps_dir / f"{data['index']:06d}.parquet")
        sealed = seal({**data, "steps": steps_digest}, self.campaign.fingerprint)
        self._reap()
        while len(self._writes) >= RECORDS_IN_FLIGHT:
            self._writes.pop(0).result()
        if self._writer is None:
            self._writer = ThreadPoolExecutor(RECORD_WRITERS,
                                              thread_name_prefix="missionsim-record")
        self._writes.append(self._writer.submit(
            atomic_write_text, self.runs_dir / f"{sealed['index']:06d}.json",
            json.dumps(sealed, default=json_default) + "\n"))
        self.found[sealed["index"]] = sealed
        if len(self.found) >= shard_store.SHARD_RUNS:
            self._pack()

    def _reap(self) -> None:
        """Forget the record files written; raise the error of the first that failed."""
        if any(f.done() for f in self._writes):
            done = [f for f in self._writes if f.done()]
            self._writes = [f for f in self._writes if not f.done()]
            for f in done:
                f.result()

    def settle(self, quiet: bool = False) -> None:
        """Wait for every record file being written; raise the first error (unless
        ``quiet``)."""
        writes, self._writes = self._writes, []
        errors = [e for e in (f.exception() for f in writes) if e is not None]
        if errors and not quiet:
            raise errors[0]

    def assemble(self) -> pd.DataFrame:
        """Build ``runs.parquet`` from the records on disk, in run order, and write it.

        MissionsimError unless every run of the campaign has its one record: a campaign
        never reports success with runs missing.
        """
        self.flush()
        self.settle()
        table = self.runs_table()
        missing = table.missing()
        if len(missing):
            raise MissionsimError(f"{self.out}: {len(missing)} of {len(self.campaign.runs)} runs "
                                  f"have no record (run {missing[0]} first); continue with "
                                  f"{option('resume')}")
        from missionsim.campaign.assembly import ShardChanged

        try:
            atomic_write_parquet(table, self.out / RUNS_TABLE)  # streamed, a window at a time
        except ShardChanged as e:
            raise _changed(Path(str(e))) from None
        return pd.read_parquet(self.out / RUNS_TABLE)  # exactly what a user loads

    def runs_table(self) -> Any:
        """The runs table of the shards and the records on disk (checked again: a file
        changed while the campaign ran is an error), to be streamed (:mod:`.assembly`)."""
        from missionsim.campaign.assembly import (
            RunsTable,
            ShardChanged,
            records_source,
            shard_source,
        )

        sources = []
        for entry in self.shards.entries:
            path = self.out / SHARDS_DIR / entry["name"]
            try:  # every read of the shard checks its bytes (in the windows too)
                sources.append(shard_source(path, entry["sha256"]))
            except ShardChanged:
                raise _changed(path) from None
        records = []
        for index in sorted(self.found):
            path = self.runs_dir / f"{index:06d}.json"
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # no record: the run is missing
            spec = self.campaign.runs[index]
            problem = record_problem(data, index, spec, self.campaign.fingerprint)
            if problem:
                raise MissionsimError(f"{path}: {problem} (changed while the campaign ran?); "
                                      f"continue with {option('resume')}")
            records.append(data)
        journal = records_source(records)
        return RunsTable([*sources, *([journal] if journal else [])], len(self.campaign.runs),
                         self.campaign.override_keys, self.campaign.base.to_dict())


def _steps_files(folder: Path) -> list[int]:
    """The runs of the steps files of ``folder`` (``NNNNNN.parquet``), in run order."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return sorted(int(n[:6]) for n in names if steps_store.RUN_FILE.match(n))


def _changed(path: Path) -> MissionsimError:
    return MissionsimError(f"{path}: is not the shard the index names (changed while the "
                           f"campaign ran?); continue with {option('resume')}")


#: What missionsim writes inside its subfolders, by folder (``--force`` removes these only).
_OWN_ENTRIES = {RUNS_DIR: re.compile(r"^\d{6}\.json$|^\..*\.tmp$"),
                SHARDS_DIR: re.compile(r"^\d{6}\.parquet$|^index\.json$|^\..*\.tmp$"),
                STEPS_DIR: re.compile(r"^(shard-)?\d{6}\.parquet$|^\..*\.tmp$"),
                "figures": re.compile(r"^[\w.-]+\.png$|^\..*\.tmp$"),
                SET_ASIDE_DIR: re.compile(r"^(runs|steps|shards)$")}
_SET_ASIDE_ENTRIES = re.compile(r"^((shard-)?\d{6}\.(json|parquet)|index\.json)(\.\d+)?$")


def clear_owned(out: Path) -> None:
    """Remove what missionsim writes in a campaign folder (:data:`OWNED`), nothing else: a
    link is unlinked, never followed; in ``runs/``, ``steps/``, ``figures/`` and
    ``set-aside/`` only the entries named as missionsim names them go (a folder is removed
    once it is empty); ``index.html`` only when it is a page missionsim wrote.  The names are
    those the folder's ``.missionsim.json`` lists (all of :data:`OWNED` for a folder of an
    earlier version, which has none)."""
    try:
        listed = json.loads((out / MARKER).read_text(encoding="utf-8"))["writes"]
        names = [n for n in OWNED if n in listed or n == MARKER]
    except (OSError, ValueError, KeyError, TypeError):
        names = list(OWNED)
    entered = entered_files(out)  # None: a folder of an earlier version, by names alone
    for name in names:
        path = out / name
        if path.is_symlink():
            path.unlink()
        elif name == "figures" and path.is_dir() and entered is not None:
            _clear_entered(path, entered)
        elif name in _OWN_ENTRIES and path.is_dir():
            _clear_folder(path, _OWN_ENTRIES[name])
        elif name == "index.html" and path.exists() and not is_own_page(path):
            continue
        elif path.is_dir():
            shutil.rmtree(path)  # never follows a link inside
        elif path.exists() and (entered is None or name == MARKER
                                or _is_entered(path, name, entered)):
            path.unlink()


def _is_entered(path: Path, rel: str, entered: dict[str, str]) -> bool:
    """Whether ``path`` is a file missionsim wrote and nobody changed since: listed in the
    marker as ``rel`` with the digest it has."""
    return entered.get(rel) is not None and file_digest(path) == entered[rel]


def _clear_entered(folder: Path, entered: dict[str, str]) -> None:
    """``figures/``: remove the entered files (and temp files), keep anything else."""
    for entry in os.scandir(folder):
        path = Path(entry.path)
        if entry.is_symlink():
            path.unlink()
        elif entry.is_file(follow_symlinks=False) and (
                re.match(r"^\..*\.tmp$", entry.name)
                or _is_entered(path, f"figures/{entry.name}", entered)):
            path.unlink()
    try:
        folder.rmdir()
    except OSError:  # something of the user's is left in it: it stays
        pass


def _clear_folder(folder: Path, own: re.Pattern[str]) -> None:
    for entry in os.scandir(folder):
        path = Path(entry.path)
        if not own.match(entry.name):
            continue
        if entry.is_symlink() or not entry.is_dir(follow_symlinks=False):
            path.unlink()
        elif folder.name == SET_ASIDE_DIR:  # set-aside/runs, set-aside/steps, set-aside/shards
            _clear_folder(path, _SET_ASIDE_ENTRIES)
        else:
            shutil.rmtree(path)  # a folder in a record's place
    try:
        folder.rmdir()
    except OSError:  # something of the user's is left in it: it stays
        pass


def _holds_campaign_manifest(out: Path) -> bool:
    try:
        return is_campaign_manifest(json.loads((out / MANIFEST).read_text(encoding="utf-8")))
    except (OSError, ValueError):
        return False


def _check_same_campaign(out: Path, found: dict[str, Any], campaign: Campaign) -> None:
    """Raise MissionsimError unless the manifest ``found`` is this campaign's."""
    if not is_campaign_manifest(found):
        raise MissionsimError(f"{out}: {option('resume')}: {MANIFEST} is not a campaign manifest")
    if found.get("fingerprint") == campaign.fingerprint:
        return
    if found.get("format") not in RESUMABLE:
        why = (f"was started by an older missionsim (format {found.get('format')}), whose "
               "records cannot be checked")
    else:
        changed = changed_inputs(found.get("inputs") or {}, campaign.input_hashes)
        code = changed_code(found.get("code") or {}, campaign.code)
        why = (f"holds another campaign: the input file {changed[0]} changed since it was "
               "started" if changed else f"holds another campaign: {code}" if code
               else "holds another campaign (the campaign file or its base scenario changed "
               "since it was started)")
    raise MissionsimError(f"{out}: {option('resume')}: the folder {why}; start over with {option('force')} or "
                          f"choose another {option('out')}")


def _check_inputs_outside(out: Path, campaign: Campaign, written: tuple[str, ...]) -> None:
    """Raise MissionsimError when a file the campaign reads lies where it would write."""
    targets = [(out / name).resolve() for name in written]
    for source in [campaign.file, campaign.scenario_file, *map(Path, campaign.input_hashes)]:
        real = Path(source).resolve()
        for target in targets:
            if real == target or target in real.parents:
                raise MissionsimError(f"{out}: {option('out')} would overwrite {source}, which this "
                                      f"campaign reads; choose another {option('out')}")


def _mark_writes(out: Path) -> None:
    """The folder's ``.missionsim.json`` names every entry a campaign writes now (a folder
    of format 3 had no ``shards``), so ``--force`` clears them."""
    try:
        data = json.loads((out / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if isinstance(data, dict) and isinstance(data.get("writes"), list):
        data["writes"] = list(dict.fromkeys([*data["writes"], *OWNED]))
        data["format"] = FORMAT
        atomic_write_text(out / MARKER, json.dumps(data) + "\n")


def read_manifest(out: str | os.PathLike) -> dict[str, Any]:
    path = Path(out) / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise MissionsimError(f"{path}: cannot read the campaign manifest: {e}") from None
    if not isinstance(data, dict):
        raise MissionsimError(f"{path}: not a campaign manifest (a JSON {type(data).__name__})")
    return data


def read_runs_table(path: Path) -> pd.DataFrame:
    """``runs.parquet`` read back and checked to be a runs table of missionsim's (the identity
    columns and ``run``, statuses ``ok`` or ``failed``, distinct whole run indices).
    :class:`~missionsim.errors.ResultError` (one line naming the file) otherwise."""
    import pyarrow

    def bad(why: str) -> ResultError:
        return ResultError(f"{path}: {why}; not a runs table of missionsim's (a campaign "
                           f"rewrites it with {option('resume')})")

    try:
        frame = pd.read_parquet(path)
    except (OSError, ValueError, pyarrow.ArrowException) as e:
        raise bad(f"cannot read it as parquet ({type(e).__name__}: {e})") from None
    missing = [c for c in [*IDENTITY, RUN] if c not in frame.columns]
    if missing:
        raise bad(f"has no column {missing[0]!r}")
    if not frame["status"].isin(["ok", "failed"]).all():
        raise bad("has a status other than 'ok' or 'failed'")
    if not pd.api.types.is_integer_dtype(frame[RUN]) or frame[RUN].duplicated().any():
        raise bad(f"its {RUN!r} column is not distinct whole run indices")
    if not frame["case"].map(lambda v: isinstance(v, str)).all():
        raise bad("its 'case' column is not text")
    return frame


def folder_state(out: Path, runs: int) -> str:
    """What a campaign folder holds, from its shard index and the names in ``runs/`` alone
    (nothing is read or checked one by one, so it answers at once at 10^6 runs): for
    ``--dry-run``; a resume checks all of it."""
    index, why = shard_store.read_index(out)
    entries = index["shards"] if index is not None else []
    packed = {}
    for e in entries:
        packed[e["name"]] = (e["rows"], int(e.get("ok", e["rows"])))
    ok = sum(o for _, o in packed.values())
    try:
        names = [e.name for e in os.scandir(out / RUNS_DIR)
                 if re.match(r"^\d{6}\.json$", e.name)]
    except OSError:
        names = []
    loose = len(names)
    done = min(runs, ok + loose)
    damaged = f"; {SHARDS_DIR}/{shard_store.INDEX} {why}" if why else ""
    return (f"{len(packed)} shards of {sum(r for r, _ in packed.values())} runs ({ok} ok) and "
            f"{loose} records in {RUNS_DIR}/: about {done} of {runs} runs done, "
            f"{runs - done} to run (a resume checks them){damaged}")


def read_steps(out: str | os.PathLike, columns: list[str] | None = None) -> pd.DataFrame | None:
    """The steps of a campaign folder (``--steps``) in run order, a DataFrame, or None when it
    has none: each run's from its steps shard or its steps file (:func:`.steps.read_steps`);
    nothing is moved.  Reads folders of every layout (a steps file per run, shards with or
    without steps shards)."""
    index, _ = shard_store.read_index(Path(out))
    return steps_store.read_steps(out, index, columns)


def read_runs(out: Path, manifest: dict[str, Any]) -> pd.DataFrame:
    """The runs of a campaign folder for a reader (``missionsim report``, ``compare``):
    ``runs.parquet`` when it is there (checked), else the runs finished so far, from the
    shards (those whose bytes are their index entry's) and the whole records of ``runs/``;
    nothing is moved."""
    if (out / RUNS_TABLE).is_file():
        return read_runs_table(out / RUNS_TABLE)
    from missionsim.campaign.assembly import ShardChanged

    table = _unassembled(out, manifest)
    if not isinstance(table, pd.DataFrame):
        try:
            return table.to_pandas()
        except ShardChanged as e:
            raise ResultError(f"{e}: changed while it was read; read the folder again") from None
    return table


def _unassembled(out: Path, manifest: dict[str, Any]) -> Any:
    """The runs of a folder without ``runs.parquet``: a DataFrame of the records of ``runs/``
    when no shard is indexed, else a streamed :class:`~missionsim.campaign.assembly.RunsTable`
    of the shards whose bytes are their index entry's and the records."""
    override_keys, base = manifest.get("override_keys", []), manifest.get("base", {})
    index, _ = shard_store.read_index(out)
    if index is None or not index["shards"]:
        return runs_frame(read_records(out), override_keys, base)
    from missionsim.campaign.assembly import (
        RunsTable,
        ShardChanged,
        records_source,
        shard_source,
    )

    sources = []
    for entry in index["shards"]:
        path = out / SHARDS_DIR / entry["name"]
        try:
            if path.is_file() and not path.is_symlink():
                sources.append(shard_source(path, entry["sha256"]))
        except ShardChanged:
            continue
    journal = records_source(list(read_records(out).values()))
    n = max([int(manifest.get("runs") or 0), *(int(s.runs.max()) + 1 for s in sources
                                                if len(s.runs))])
    return RunsTable([*sources, *([journal] if journal else [])], n, override_keys, base)


def runs_batches(out: Path, manifest: dict[str, Any],
                 columns: Callable[[str, Any], bool] | None = None,
                 rows: int = 1 << 16) -> Iterator[pd.DataFrame]:
    """The runs :func:`read_runs` gives, as DataFrames of at most about ``rows`` runs in run
    order, with the columns ``columns(name, arrow type)`` keeps (None: all; ``status`` and
    ``run`` always), never the whole table at once (:mod:`missionsim.campaign.streamed`):
    ``runs.parquet``'s batches (its identity, statuses and distinct run indices checked as
    :func:`read_runs_table` does), else the windows of the shards."""
    import pyarrow
    import pyarrow.parquet as pq

    def wanted(schema: pyarrow.Schema) -> list[str]:
        return [f.name for f in schema if columns is None or f.name in ("status", RUN)
                or columns(f.name, f.type)]

    path = out / RUNS_TABLE
    if not path.is_file():
        table = _unassembled(out, manifest)
        if isinstance(table, pd.DataFrame):
            numeric = {c: pd.api.types.is_numeric_dtype(table[c])
                       and not pd.api.types.is_bool_dtype(table[c]) for c in table.columns}
            yield table[[c for c in table.columns if columns is None or c in ("status", RUN)
                         or columns(c, pyarrow.float64() if numeric[c] else pyarrow.string())]]
            return
        from missionsim.campaign.assembly import ShardChanged

        try:
            for window in table.windows():
                yield window.select(wanted(window.schema)).to_pandas()
        except ShardChanged as e:
            raise ResultError(f"{e}: changed while it was read; read the folder again") from None
        return

    def bad(why: str) -> ResultError:
        return ResultError(f"{path}: {why}; not a runs table of missionsim's (a campaign "
                           f"rewrites it with {option('resume')})")

    try:
        # not pre-buffered: pyarrow would keep every row group's bytes it read until the end
        # (the whole file: 190 MB of 10^6 runs), where a batch at a time is wanted
        parquet = pq.ParquetFile(path, pre_buffer=False)
        names = parquet.schema_arrow.names
        missing = [c for c in [*IDENTITY, RUN] if c not in names]
        if missing:
            raise bad(f"has no column {missing[0]!r}")
        if not pyarrow.types.is_integer(parquet.schema_arrow.field(RUN).type):
            raise bad(f"its {RUN!r} column is not distinct whole run indices")
        keep = wanted(parquet.schema_arrow)
        seen = np.zeros(0, dtype=bool)
        for batch in parquet.iter_batches(batch_size=rows, columns=keep):
            frame = batch.to_pandas()
            if not frame["status"].isin(["ok", "failed"]).all():
                raise bad("has a status other than 'ok' or 'failed'")
            run = frame[RUN].to_numpy()
            if len(run) and (run.min() < 0 or len(np.unique(run)) < len(run)):
                raise bad(f"its {RUN!r} column is not distinct whole run indices")
            if len(run) and run.max() >= seen.size:
                seen = np.concatenate([seen, np.zeros(int(run.max()) + 1 - seen.size, bool)])
            if seen[run].any():
                raise bad(f"its {RUN!r} column is not distinct whole run indices")
            seen[run] = True
            if "case" in frame and not frame["case"].map(lambda v: isinstance(v, str)).all():
                raise bad("its 'case' column is not text")
            yield frame
    except (OSError, ValueError, pyarrow.ArrowException) as e:
        raise bad(f"cannot read it as parquet ({type(e).__name__}: {e})") from None
