"""The result store of a campaign directory: one atomic file per finished run, a manifest,
resume and force, and the assembled ``runs.parquet``.

Layout of ``DIR``::

    campaign.json      manifest: what campaign made the directory (fingerprint of every run)
    campaign.toml      a copy of the campaign file, scenario.toml a copy of the base scenario
    runs/000042.json   one record per finished run, written atomically (temp file + rename)
    steps/000042.parquet  per-tick steps of the run (with --steps): one parquet dataset
    runs.parquet       every run, in run order (assembled at the end)
    summary.csv        per-case statistics

A run is done once its record file exists; a campaign killed at any point (SIGKILL included)
leaves whole records only, and ``--resume`` runs what is missing (and retries failed runs).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from missionsim.campaign.spec import Campaign, RunSpec, build_scenario
from missionsim.campaign.worker import RunRecord
from missionsim.errors import MissionsimError
from missionsim.kernel.mission import SUMMARY_SCALARS as MISSION_SUMMARY_SCALARS
from missionsim.outputs import atomic_write_parquet, atomic_write_text
from missionsim.provenance import chosen_components, provenance

MANIFEST = "campaign.json"
RUNS_DIR = "runs"
STEPS_DIR = "steps"
RUNS_TABLE = "runs.parquet"
SUMMARY_CSV = "summary.csv"
FORMAT = 1
#: Everything a campaign writes into its directory; ``--force`` removes these and nothing else.
OWNED = (MANIFEST, "campaign.toml", "scenario.toml", RUNS_DIR, STEPS_DIR, RUNS_TABLE,
         SUMMARY_CSV, "figures", "index.html", "paired.csv")
IDENTITY = ["case", "replication", "seed", "status", "error"]
_RECORD = re.compile(r"^(\d+)\.json$")


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _one_per_override_set(runs):
    """One run per distinct set of component choices (the scenarios differ only there)."""
    from missionsim.provenance import CHOOSERS

    keys = [f"{section}.{key}" for _, section, key in CHOOSERS]
    seen: dict[tuple, RunSpec] = {}
    for spec in runs:
        seen.setdefault(tuple(repr(spec.overrides.get(k)) for k in keys), spec)
    return list(seen.values())


def fingerprint(campaign: Campaign) -> str:
    """A hash of the base scenario and every run spec: what a resumed directory must match."""
    data = {"base": campaign.base.to_dict(), "runs": [r.to_dict() for r in campaign.runs]}
    text = json.dumps(data, sort_keys=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


class RunStore:
    """The directory of one campaign."""

    def __init__(self, out: Path, campaign: Campaign, steps: bool) -> None:
        self.out = out
        self.campaign = campaign
        self.steps = steps
        self.runs_dir = out / RUNS_DIR
        self.steps_dir = out / STEPS_DIR

    # ---- opening ------------------------------------------------------------------------------

    @classmethod
    def open(cls, out: str | os.PathLike, campaign: Campaign, *, resume: bool = False,
             force: bool = False, steps: bool | None = None) -> RunStore:
        """Create ``out``, or reopen it with ``resume``, or clear it with ``force``.

        An existing non-empty directory is never overwritten without one of the two.
        """
        out = Path(out)
        cls.check(out, campaign, resume=resume, force=force, steps=steps)
        if resume and (out / MANIFEST).is_file():
            return cls._reopen(out, campaign, steps)
        if out.exists() and any(out.iterdir()):
            for name in OWNED:
                p = out / name
                if p.is_dir():
                    shutil.rmtree(p)
                elif p.exists():
                    p.unlink()
        store = cls(out, campaign, bool(steps))
        store._create()
        return store

    @staticmethod
    def check(out: Path, campaign: Campaign, *, resume: bool = False, force: bool = False,
              steps: bool | None = None) -> bool:
        """Raise the MissionsimError that :meth:`open` would raise, change nothing; return
        whether the store will keep steps (a resumed campaign keeps its own choice)."""
        if resume and force:
            raise MissionsimError("--resume and --force exclude each other")
        if out.exists() and not out.is_dir():
            raise MissionsimError(f"{out}: exists and is not a directory")
        manifest = out / MANIFEST
        if resume and manifest.is_file():
            found = read_manifest(out)
            if found.get("fingerprint") != fingerprint(campaign):
                raise MissionsimError(f"{out}: --resume: the directory holds another campaign "
                                      "(the campaign file or its base scenario changed since it "
                                      "was started); start over with --force or choose another "
                                      "--out")
            if steps and not found.get("steps"):
                raise MissionsimError(f"{out}: --resume --steps: the campaign was started "
                                      "without --steps; start over with --force to record steps")
            return bool(found.get("steps"))
        if out.exists() and any(out.iterdir()):
            if resume:
                raise MissionsimError(f"{out}: --resume: not a campaign directory (no "
                                      f"{MANIFEST})")
            if not force:
                raise MissionsimError(f"{out}: exists; continue it with --resume or start over "
                                      "with --force")
        return bool(steps)

    def _create(self) -> None:
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        if self.steps:
            self.steps_dir.mkdir(exist_ok=True)
        c = self.campaign
        shutil.copyfile(c.file, self.out / "campaign.toml")
        shutil.copyfile(c.scenario_file, self.out / "scenario.toml")
        manifest = {
            "format": FORMAT, "name": c.name, "campaign_file": str(c.file),
            "scenario_file": str(c.scenario_file), "fingerprint": fingerprint(c),
            "runs": len(c.runs), "steps": self.steps, "override_keys": c.override_keys,
            "group_keys": c.group_keys, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "base": c.base.to_dict(), "maps": c.maps, "sweep_axes": c.axes,
            "report": c.report.to_dict(),
            "cases": [{"name": case.name, "overrides": case.overrides} for case in c.cases],
            "sweep": c.sweep, "linked": c.linked, "replications": c.replications,
            "provenance": provenance(chosen_components(
                build_scenario(c.base, spec) for spec in _one_per_override_set(c.runs))),
        }
        atomic_write_text(self.out / MANIFEST, json.dumps(manifest, indent=2,
                                                          default=_json_default) + "\n")

    @classmethod
    def _reopen(cls, out: Path, campaign: Campaign, steps: bool | None) -> RunStore:
        manifest = read_manifest(out)
        store = cls(out, campaign, bool(manifest.get("steps")))
        for stale in out.rglob(".*.tmp"):  # temp files of a campaign that was killed
            stale.unlink(missing_ok=True)
        store.runs_dir.mkdir(exist_ok=True)
        if store.steps:
            store.steps_dir.mkdir(exist_ok=True)
        return store

    # ---- runs ---------------------------------------------------------------------------------

    def records(self) -> dict[int, dict[str, Any]]:
        """The finished runs on disk, by run index."""
        return read_records(self.out)

    def pending(self) -> tuple[list[RunSpec], int]:
        """The runs still to do (missing or failed) and how many are done and ``ok``."""
        done = {i for i, r in self.records().items() if r.get("status") == "ok"}
        return [s for s in self.campaign.runs if s.index not in done], len(done)

    def write(self, record: RunRecord) -> None:
        """Store one finished run: its steps first (if kept), then its record (the commit)."""
        name = f"{record.index:06d}"
        if self.steps and record.steps is not None:
            frame = record.steps.copy()
            frame.insert(0, "run", record.index)
            frame.insert(1, "case", record.case)
            frame.insert(2, "replication", record.replication)
            atomic_write_parquet(frame, self.steps_dir / f"{name}.parquet")
        atomic_write_text(self.runs_dir / f"{name}.json",
                          json.dumps(record.to_json(), default=_json_default) + "\n")

    def assemble(self) -> pd.DataFrame:
        """Build ``runs.parquet`` from the records on disk, in run order, and write it."""
        frame = runs_frame(self.records(), self.campaign.override_keys,
                           self.campaign.base.to_dict())
        atomic_write_parquet(frame, self.out / RUNS_TABLE)
        return pd.read_parquet(self.out / RUNS_TABLE)  # exactly what a user loads


def read_manifest(out: str | os.PathLike) -> dict[str, Any]:
    path = Path(out) / MANIFEST
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise MissionsimError(f"{path}: cannot read the campaign manifest: {e}") from None


def read_records(out: str | os.PathLike) -> dict[int, dict[str, Any]]:
    """Every whole run record under ``out/runs/``, by run index."""
    records: dict[int, dict[str, Any]] = {}
    runs_dir = Path(out) / RUNS_DIR
    if not runs_dir.is_dir():
        return records
    for entry in os.scandir(runs_dir):
        m = _RECORD.match(entry.name)
        if not m:
            continue
        try:
            with open(entry.path, encoding="utf-8") as fh:
                records[int(m.group(1))] = json.load(fh)
        except (OSError, ValueError):
            continue  # unreadable: counts as not done
    return records


#: The scalars of a mission summary (SPEC 3.4), for the columns of a campaign with no ``ok`` run.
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
    defaults = {k: _dotted(base, k) for k in override_keys}
    rows = []
    for i in sorted(records):
        r = records[i]
        overrides = r.get("overrides", {})
        summary = r.get("summary", {})
        row = [r["case"], r["replication"], r["seed"], r["status"], r.get("error")]
        row += [overrides.get(k, defaults[k]) for k in override_keys]
        row += [summary.get(k, np.nan) for k in metric_keys]
        row.append(i)
        rows.append(row)
    frame = pd.DataFrame(rows, columns=[*IDENTITY, *override_keys, *metric_keys, "run"])
    frame["error"] = frame["error"].astype(pd.StringDtype())  # the same dtype with no failures
    for k in override_keys:  # list values (vehicle.speeds) as text, so every column is flat
        if frame[k].map(lambda v: isinstance(v, list)).any():
            frame[k] = frame[k].map(json.dumps)
    return frame


def _dotted(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node
