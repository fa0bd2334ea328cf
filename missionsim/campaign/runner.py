"""Run a campaign: validate it, open its directory, run what is missing, assemble the tables."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from missionsim.campaign.executors import make_executor
from missionsim.campaign.model import Campaign, RunSpec
from missionsim.campaign.progress import CampaignProgress
from missionsim.campaign.spec import load_campaign, split_settings
from missionsim.campaign.store import MANIFEST, SUMMARY_CSV, RunStore, folder_state
from missionsim.campaign.summary import summarize
from missionsim.campaign.worker import Job, execute
from missionsim.environment import (
    check_compiled_cache,
    check_environment,
    compiled_cache_problem,
)
from missionsim.outputs import atomic_write_text


@dataclass
class CampaignOutcome:
    """What a finished campaign gives: its runs and summary tables, and where they are."""

    campaign: Campaign
    out: Path
    runs: pd.DataFrame
    summary: pd.DataFrame
    ran: int  # runs executed by this call (the rest were on disk)

    @property
    def failed(self) -> int:
        return int((self.runs.status == "failed").sum())


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def execute_campaign(path: str | os.PathLike, *, workers: int | None = None,
                     out: str | os.PathLike | None = None, resume: bool = False,
                     force: bool = False, executor: str = "process",
                     scheduler: str | None = None, steps: bool | None = None,
                     progress: str = "auto",
                     log: Callable[[str], None] | None = None,
                     warn: Callable[[str], None] | None = None,
                     overrides: Mapping[str, Any] | None = None) -> CampaignOutcome:
    """Run the campaign file ``path``; see :func:`run_campaign` for the options.

    Everything that can be wrong with the input is raised (as a ConfigError or another
    MissionsimError) before the first run starts.  The folder is locked from before its first
    change to after ``summary.csv``.  Ctrl-C raises KeyboardInterrupt after the workers are
    stopped; the runs finished so far stay on disk for ``resume``.  ``log`` gets the progress
    lines, ``warn`` (default ``log``) one line per record a resume set aside.  ``overrides``
    (dotted key -> value) change the base scenario of every run.
    """
    check_environment()
    campaign = load_campaign(path, overrides)
    check_compiled_cache()  # the input first; then, before anything is touched, the cache
    out_dir = Path(out) if out is not None else Path("reports") / campaign.name
    workers = default_workers() if workers is None else int(workers)
    keep_steps = RunStore.check(out_dir, campaign, resume=resume, force=force, steps=steps)
    # the executor starts before the folder is touched: a scheduler that cannot be reached
    # leaves nothing behind
    pool = make_executor(executor, workers, Job.here(campaign.base, keep_steps), scheduler,
                         runs=len(campaign.runs))
    say = log or (lambda text: None)
    alert = warn or say
    try:
        with RunStore.open(out_dir, campaign, resume=resume, force=force, steps=steps,
                           what=f"missionsim campaign {path}") as store:
            for line in [*store.set_aside, *store.notes]:
                alert(line)
            pending, done = store.pending()
            say(f"campaign {campaign.name}: {campaign.describe()} -> {out_dir}")
            if done:
                say(f"resuming: {done} runs on disk, {len(pending)} to run")
            if pending:
                with CampaignProgress(campaign.name, len(campaign.runs), done, progress) as bar:
                    for record in pool.run(pending):
                        store.write(record)
                        bar.advance(failed=record.status != "ok")
            pool.close()
            runs = store.assemble()
            summary = summarize(runs, campaign.group_keys, campaign.override_keys)
            atomic_write_text(out_dir / SUMMARY_CSV, summary.to_csv(index=False))
    finally:
        pool.close()
    return CampaignOutcome(campaign, out_dir, runs, summary, len(pending))


#: The most runs a dry run checks one by one (as a start would); beyond, it counts them
DRY_RUN_CHECKED = 100_000
#: The most values of a swept key a dry run lists; beyond, the first and the last
DRY_RUN_VALUES = 20


#: How many missions a dry run times for its estimate of the wall time, at most, and the
#: seconds of timing after which it stops early (one mission is always timed)
DRY_RUN_TIMED = 3
DRY_RUN_BUDGET = 20.0


def dry_run(path: str | os.PathLike, out: str | os.PathLike | None = None,
            overrides: Mapping[str, Any] | None = None, workers: int | None = None,
            timed: int = DRY_RUN_TIMED) -> list[str]:
    """What ``execute_campaign`` would run, as lines of text, writing nothing: the base
    scenario and its overrides, every case, the sweep and the sample, the number of runs, an
    estimate of the wall time and the output folder (and whether it exists).

    Up to :data:`DRY_RUN_CHECKED` runs, every run's scenario and map is checked as a real
    start would; beyond, the runs are counted, not expanded (10^18 runs answer at once), and a
    line says that they were not checked one by one.  The estimate (:func:`time_estimate`)
    runs up to ``timed`` of the campaign's missions here, in this process, and writes nothing
    of them; ``timed=0`` skips it."""
    campaign = load_campaign(path, overrides, expand_runs=False)
    many = campaign.run_count > DRY_RUN_CHECKED
    if not many:
        campaign = load_campaign(path, overrides)
    out_dir = Path(out) if out is not None else Path("reports") / campaign.name
    lines = [f"campaign {campaign.name}: {campaign.describe()}",
             f"base scenario: {campaign.scenario_file}"]
    if many:
        lines.append(f"more than {DRY_RUN_CHECKED} runs: counted, not checked one by one (the "
                     "base scenario and the campaign's tables were checked)")
    in_file, base = split_settings(overrides or {})
    for key, value in in_file.items():
        lines.append(f"  set in the campaign: {key} = {value!r}")
    for key, value in base.items():
        lines.append(f"  overridden: {key} = {value!r}")
    lines.append(f"replications: {campaign.replications} per case and sweep point"
                 + (f", on {campaign.maps} random maps" if campaign.maps else ""))
    if campaign.design is not None:
        d = campaign.design.to_dict()
        extra = ", ".join(f"{k} = {d[k]}" for k in d if k not in ("method", "keys"))
        lines.append(f"design {d['method']} ({extra}) over {', '.join(campaign.design.names)}: "
                     f"each point a case, listed below")
    for case in campaign.cases:
        settings = ", ".join(f"{k} = {v!r}" for k, v in case.overrides.items()) or "the base"
        lines.append(f"case {case.name}: {settings}")
    for key, values in campaign.sweep.items():
        moves = f" (with {campaign.linked[key]})" if key in campaign.linked else ""
        shown = (f"{values}" if len(values) <= DRY_RUN_VALUES else
                 f"[{', '.join(map(repr, values[:3]))}, ..., {values[-1]!r}] "
                 f"({len(values)} values)")
        lines.append(f"sweep {key}{moves}: {shown}")
    for key, dist in campaign.sample.items():
        params = ", ".join(f"{k}={v:g}" for k, v in dist.params)
        lines.append(f"sample {key}: {dist.name}({params})")
    problem = compiled_cache_problem() if timed > 0 else None
    if problem:
        lines.append(f"not timed: {problem}")
    elif timed > 0:
        lines += time_estimate(campaign, default_workers() if workers is None else workers,
                               timed)
    state = "exists" if out_dir.exists() else "new"
    lines.append(f"output folder: {out_dir} ({state}); nothing was written")
    if (out_dir / MANIFEST).is_file():
        lines.append(f"on disk: {folder_state(out_dir, campaign.run_count)}")
    return lines


def timed_specs(campaign: Campaign, timed: int) -> list[RunSpec]:
    """The runs a dry run times: ``timed`` of them spread evenly over the run order (which is
    case by case, so the first and the last case are among them); with runs not expanded, the
    first replication of each case at the first sweep point, without the sample's draws."""
    if campaign.runs:
        n = len(campaign.runs)
        picks = sorted({round(i * (n - 1) / max(1, timed - 1)) for i in range(timed)})
        return [campaign.runs[i] for i in picks[:timed]]
    first = {k: v[0] for k, v in campaign.sweep.items()}
    return [RunSpec(i, case.name, 0, 0, campaign.seed, {**case.overrides, **first})
            for i, case in enumerate(campaign.cases[:timed])]


def time_estimate(campaign: Campaign, workers: int, timed: int = DRY_RUN_TIMED,
                  clock: Callable[[], float] = time.perf_counter) -> list[str]:
    """Lines estimating the campaign's wall time from a few of its missions, timed here.

    Up to ``timed`` runs (:func:`timed_specs`) are executed one after the other in this
    process, as a worker executes them (nothing is written), stopping early once
    :data:`DRY_RUN_BUDGET` seconds are spent.  The estimate is a start-up plus runs x the
    median time of a mission / the workers that share them (min(workers, runs)): the runs are
    spread over the workers, each running one mission at a time, and every worker pays the
    start-up once, at the same time as the others.  The start-up is what the first timed
    mission took beyond the median (this process's first imports and compiled kernels, as a
    fresh worker's), 0 when it was not slower.  Not in it: the variation between missions
    beyond what the timed ones show (their range is printed) and an uneven last round of
    runs."""
    job = Job.here(campaign.base, False)
    times: list[float] = []
    failed: list[str] = []
    spent = 0.0
    for spec in timed_specs(campaign, timed):
        start = clock()
        record = execute(spec, job)
        took = clock() - start
        spent += took
        times.append(took)
        if record.status != "ok":
            failed.append(f"{spec.run_id}: {record.error}")
        if spent > DRY_RUN_BUDGET:
            break
    runs = campaign.run_count
    share = max(1, min(int(workers), runs))
    per = statistics.median(times)
    startup = max(0.0, times[0] - per) if len(times) > 1 else 0.0
    total = startup + runs * per / share
    lines = [f"estimated wall time: {_duration(total)} ({runs} runs x {per:.3g} s a mission, "
             f"the median of {len(times)} timed here ({min(times):.3g}-{max(times):.3g} s), / "
             f"{share} worker{'s' * (share != 1)}, + {startup:.3g} s start-up of a worker)"]
    lines += [f"  a timed mission failed: {line}" for line in failed]
    return lines


def _duration(seconds: float) -> str:
    """A wall time in words: 42 s, 3.5 min, 2.1 h, 3.2 days."""
    if seconds < 90:
        return f"{seconds:.3g} s"
    if seconds < 5400:
        return f"{seconds / 60:.3g} min"
    if seconds < 172_800:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 86_400:.3g} days"


def run_campaign(path: str | os.PathLike, workers: int | None = None,
                 out: str | os.PathLike | None = None, **options: Any) -> pd.DataFrame:
    """Run a Monte-Carlo campaign (docs/reference.md, Campaign file) and return its runs table (``runs.parquet``).

    ``workers``: worker processes (default: the CPUs this process may use).  ``out``: the
    campaign directory (default ``reports/<name>/``); an existing one is continued with
    ``resume=True`` or cleared with ``force=True``, never silently overwritten.  Further
    options: ``executor`` (``"process"`` or ``"dask"``), ``scheduler`` (a Dask scheduler
    address; default a LocalCluster), ``steps`` (keep every run's per-tick steps), ``progress``
    (``"auto"``, ``"rich"``, ``"plain"`` or ``"quiet"``), ``overrides`` (dotted key -> value:
    changes to the base scenario of every run, the command line's ``--set``).
    """
    return execute_campaign(path, workers=workers, out=out, **options).runs
