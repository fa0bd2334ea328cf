"""The campaign store at scale: write, verify (a no-op resume), assemble and report with
synthetic records, without running missions.

    python bench/store_scale.py [--runs 10000,100000,1000000] [--keep DIR] [--steps ...]
                                [--sample] [--with-steps]

For each size a campaign file of four cases on a 12 x 10 random map is written (``max_runs``
raised to the size) and every step runs in a fresh process, so that the peak memory printed is
that step's (``ru_maxrss``: Python, numpy, pandas, pyarrow and the step):

* ``load``: ``load_campaign`` (parse, validate, expand the runs, fingerprint them); the
  campaign it gives is pickled, and the later steps start from it, so that they time the
  store alone (``report`` loads no campaign);
* ``write``: ``RunStore.open`` and ``RunStore.write`` of one synthetic record per run (1 % of
  them failed), as the campaign's supervisor does when its workers hand them over (the
  records are made ten thousand at a time outside the clock);
* ``resume``: ``RunStore.open(..., resume=True)`` and ``pending()``: every record checked, the
  runs still to do planned (none: a no-op resume);
* ``assemble``: ``RunStore.assemble()``, ``runs.parquet`` written (and read back);
* ``report``: ``missionsim.report.make_report`` of the folder (figures and index.html), as
  ``missionsim report`` chooses (the table held below the budget);
* ``report-held`` and ``report-streamed``: the same with the table held, or from streamed
  aggregates (``--streamed``), whatever the size;
* ``draws`` (not run unless named): the ``[sample]`` draws alone, ``expansion.expand`` of the
  runs, and a SHA-256 of every drawn value (printed) to compare two checkouts.

Not among the default steps, ``synthesize`` writes the folder a ``write`` and an ``assemble``
would leave, in seconds instead of the half hour they take at 10^6 on this machine: the store
opened (manifest, ledger) and ``runs.parquet`` written directly, a window of 65536 runs at a
time, with the columns and types of a table assembled from the same synthetic records (those
of the first 1000 runs, through ``runs_frame``) and values drawn as ``synthetic_records`` draws
them; for the ``report`` steps at 10^6 (``--steps load,synthesize,report-streamed``).

``--sample`` adds a ``[sample]`` of two keys (a lognormal ``fault.p1`` and a uniform integer
``vehicle.sensor_range``), drawn for every run when the campaign loads.  ``--with-steps``
keeps every run's per-tick steps (``--steps`` of ``missionsim campaign``): each synthetic
record carries ``travel_steps + 1`` rows of the steps columns, written by the store.

The records are those a mission would give (every summary scalar, values drawn from a seeded
generator), so the files have the sizes of real ones.  Prints, per step, wall seconds, CPU
seconds, the load average at its end, peak memory, and after ``write`` and ``assemble`` the
folder's size on disk and its file count.
The same script measures any checkout: run it with ``PYTHONPATH`` at the checkout to compare
(docs/performance.md, "The campaign store at scale").
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MAP = """\
name = "store-bench"
seed = 1
[map]
width = 12
height = 10
seed = 3
[vehicle]
start = [0, 0]
goal = [12, 10]
sensor_range = 3
"""

CASES = {"time": (1.0, 0.0, 0.0), "terrain": (0.0, 1.0, 0.0), "prognosis": (0.0, 0.0, 1.0),
         "weighted": (0.2, 0.3, 0.5)}
STEPS = ("load", "write", "resume", "assemble", "report")
EXTRA_STEPS = ("synthesize", "report-held", "report-streamed", "draws")  # draws: draws_step


SAMPLE = ['[sample]', '"fault.p1" = { dist = "lognorm", s = 0.2, scale = 1.5e-4 }',
          '"vehicle.sensor_range" = { dist = "randint", low = 2, high = 5 }']


def write_inputs(folder: Path, runs: int, sample: bool = False) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.toml").write_text(MAP)
    reps = max(1, runs // len(CASES))
    lines = ['name = "store-bench"', 'scenario = "scenario.toml"', "seed = 5",
             f"replications = {reps}", f"max_runs = {max(runs, 100_000)}"]
    for name, (wt, wd, wp) in CASES.items():
        lines += ["[[case]]", f'name = "{name}"', f'"cost.w_time" = {wt}',
                  f'"cost.w_terrain" = {wd}', f'"cost.w_prognosis" = {wp}']
    if sample:
        lines = [*lines[:5], *SAMPLE, *lines[5:]]
    path = folder / "campaign.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def synthetic_records(campaign, steps: bool = False):
    """One record per run, as :func:`missionsim.campaign.worker.execute` returns them (with
    ``steps``, each ok run's steps frame: one row per tick, drawn values)."""
    import numpy as np
    import pandas as pd

    from missionsim.campaign.worker import RunRecord
    from missionsim.kernel.mission import SUMMARY_SCALARS
    from missionsim.kernel.records import STEP_COLUMNS

    rng = np.random.default_rng(7)
    template = pd.DataFrame({c: rng.normal(size=64) for c in STEP_COLUMNS})
    template["t"] = np.arange(64, dtype=float)
    for spec in campaign.runs:
        if rng.random() < 0.01:
            yield RunRecord.failed(spec, "RuntimeError: a synthetic failure")
            continue
        steps = int(rng.integers(20, 60))
        summary = {}
        for key in SUMMARY_SCALARS:
            if key == "name":
                summary[key] = "store-bench"
            elif key == "seed":
                summary[key] = spec.seed
            elif key == "outcome":
                summary[key] = "goal_reached" if rng.random() < 0.9 else "fault_limit"
            elif key in ("travel_steps", "replans", "infeasible_replans", "map_draws"):
                summary[key] = steps if key == "travel_steps" else int(rng.integers(0, 9))
            elif key in ("covered_first", "covered_mid", "covered_last", "rul_alpha_lambda"):
                summary[key] = float(rng.random() < 0.9)
            else:
                summary[key] = float(rng.normal(10.0, 2.0))
        frame = None
        if steps:  # a window of the template, its truth shifted by the run
            frame = template.iloc[:steps + 1].reset_index(drop=True)
            frame = frame.assign(fault_true=frame["fault_true"] + spec.index * 1e-6)
        yield RunRecord(spec.index, spec.run_id, spec.case, spec.replication, spec.seed, "ok",
                        None, {k: float(v) for k, v in spec.overrides.items()}, summary, frame)


def synthesize(campaign, out: Path) -> int:
    """``runs.parquet`` of every run written directly (see the module's docstring); its rows."""
    import numpy as np
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    from missionsim.campaign.shards import identity_arrays
    from missionsim.campaign.store import RUNS_TABLE, RunStore
    from missionsim.campaign.table import runs_frame

    with RunStore.open(out, campaign, force=True):
        pass  # the folder, its manifest and ledger, as a campaign leaves them
    head = {}
    for record in itertools.islice(synthetic_records(campaign), 1000):
        head[record.index] = record.to_json()
    model = runs_frame(head, campaign.override_keys, campaign.base)
    schema = pa.Schema.from_pandas(model, preserve_index=False)
    ids = identity_arrays(campaign)
    n = len(ids["seed"])
    overrides = {}
    for case in pd.unique(ids["case"]):
        first = int(np.flatnonzero(ids["case"] == case)[0])
        overrides[case] = campaign.runs[first].overrides
    rng = np.random.default_rng(7)
    flags = ("covered_first", "covered_mid", "covered_last", "rul_alpha_lambda")
    counts = ("replans", "infeasible_replans", "map_draws")
    tmp = out / (RUNS_TABLE + ".tmp")
    with pq.ParquetWriter(tmp, schema) as writer:
        for a in range(0, n, 1 << 16):
            b = min(n, a + (1 << 16))
            m = b - a
            failed = rng.random(m) < 0.01
            cols = {}
            for c in model.columns:
                if c in ("case", "replication", "seed"):
                    cols[c] = ids[c][a:b]
                elif c == "status":
                    cols[c] = np.where(failed, "failed", "ok")
                elif c == "error":
                    cols[c] = np.where(failed, "RuntimeError: a synthetic failure", None)
                elif c == "run":
                    cols[c] = np.arange(a, b)
                elif c in campaign.override_keys:
                    cols[c] = [float(overrides[k][c]) if c in overrides[k] else np.nan
                               for k in ids["case"][a:b]]
                elif c == "name":
                    cols[c] = np.where(failed, None, "store-bench")
                elif c == "outcome":
                    cols[c] = np.where(failed, None, np.where(rng.random(m) < 0.9,
                                                              "goal_reached", "fault_limit"))
                elif c == "travel_steps":
                    cols[c] = rng.integers(20, 60, m).astype(float)
                elif c in counts:
                    cols[c] = rng.integers(0, 9, m).astype(float)
                elif c in flags:
                    cols[c] = (rng.random(m) < 0.9).astype(float)
                else:
                    cols[c] = rng.normal(10.0, 2.0, m)
                if model[c].dtype.kind == "f" and c not in campaign.override_keys:
                    cols[c] = np.where(failed, np.nan, np.asarray(cols[c], dtype=float))
            frame = pd.DataFrame(cols)[list(model.columns)]
            writer.write_table(pa.Table.from_pandas(frame, schema=schema, preserve_index=False))
    os.replace(tmp, out / RUNS_TABLE)
    return n


class Clock:
    """Wall and CPU seconds of this process, summed over the spans it runs (from creation)."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0
        self.start()

    def start(self) -> None:
        self._wall, self._cpu, self.running = time.perf_counter(), time.process_time(), True

    def stop(self) -> Clock:
        if self.running:
            self.wall += time.perf_counter() - self._wall
            self.cpu += time.process_time() - self._cpu
            self.running = False
        return self


def run_step(step: str, path: Path, out: Path) -> dict:
    """One step in this process; what it measured."""
    import pickle

    from missionsim.campaign.spec import load_campaign

    if step == "draws":
        return draws_step(path)
    clock = Clock()
    saved = path.parent / "campaign.pickle"
    if step == "load" or not saved.is_file():
        campaign = load_campaign(path)
        saved.write_bytes(pickle.dumps(campaign))
    else:  # the campaign as the load step left it: the steps time the store alone
        campaign = pickle.loads(saved.read_bytes())
    loaded = clock.stop()
    result: dict = {"runs": len(campaign.runs)}
    clock = Clock()
    if step == "load":
        clock = loaded
    elif step == "write":
        from missionsim.campaign.store import RunStore

        keep_steps = os.environ.get("STORE_SCALE_WITH_STEPS") == "1"
        made = synthetic_records(campaign, keep_steps)
        with RunStore.open(out, campaign, force=True, steps=keep_steps) as store:
            clock.stop()
            while True:  # made a chunk at a time outside the clock: the store's time alone
                chunk = list(itertools.islice(made, 10_000))
                if not chunk:
                    break
                clock.start()
                for record in chunk:
                    store.write(record)
                clock.stop()
            clock.start()
    elif step == "resume":
        from missionsim.campaign.store import RunStore

        with RunStore.open(out, campaign, resume=True) as store:
            pending, done = store.pending()
        result.update(pending=len(pending), done=done)
    elif step == "assemble":
        from missionsim.campaign.store import RunStore

        with RunStore.open(out, campaign, resume=True) as store:
            clock = Clock()  # the resume is its own step
            rows = len(store.assemble())
        result["rows"] = rows
    elif step == "synthesize":
        result["rows"] = synthesize(campaign, out)
    elif step in ("report", "report-held", "report-streamed"):
        from missionsim.report import make_report

        streamed = {"report": None, "report-held": False, "report-streamed": True}[step]
        result["figures"] = len(make_report(out, streamed=streamed).figures)
    clock.stop()
    result.update(seconds=clock.wall, cpu=clock.cpu, load=os.getloadavg()[0])
    result["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return result


def draws_step(path: Path) -> dict:
    """The ``[sample]`` draws alone: ``expansion.expand`` of the campaign's runs, timed, after
    loading the campaign with one replication a case (its runs' validation not timed)."""
    import hashlib
    import re

    from missionsim.campaign import expansion
    from missionsim.campaign.spec import load_campaign

    text = path.read_text()
    reps = int(re.search(r"^replications = (\d+)$", text, re.M).group(1))  # type: ignore[union-attr]
    small = path.parent / "campaign-one.toml"
    small.write_text(text.replace(f"replications = {reps}", "replications = 1"))
    c = load_campaign(small)
    clock = Clock()
    runs = expansion.expand(c.cases, c.sweep, c.linked, c.sample, reps, c.seed, c.maps,
                            c.common_random_numbers)
    clock.stop()
    values = json.dumps({k: [repr(v) for v in vs] for k, vs in runs.drawn.items()})
    return {"runs": len(runs), "seconds": clock.wall, "cpu": clock.cpu,
            "load": os.getloadavg()[0], "values_sha256": hashlib.sha256(values.encode()).hexdigest()[:16],
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def folder_size(out: Path) -> tuple[int, int]:
    """Bytes on disk (allocated blocks) and the number of files under ``out``."""
    total = files = 0
    for root, _dirs, names in os.walk(out):
        for name in names:
            st = os.lstat(os.path.join(root, name))
            total += st.st_blocks * 512
            files += 1
    return total, files


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="10000,100000,1000000",
                    help="comma-separated campaign sizes")
    ap.add_argument("--steps", default=",".join(STEPS),
                    help=f"comma-separated steps, of {', '.join(STEPS + EXTRA_STEPS)}")
    ap.add_argument("--keep", type=Path, help="keep the folders under this one")
    ap.add_argument("--sample", action="store_true", help="a [sample] of two keys")
    ap.add_argument("--with-steps", action="store_true", help="keep every run's steps")
    ap.add_argument("--json", type=Path, help="append one JSON line per step to this file")
    ap.add_argument("--one", nargs=3, metavar=("STEP", "CAMPAIGN", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        step, path, out = args.one
        print(json.dumps(run_step(step, Path(path), Path(out))))
        return
    steps = [s for s in args.steps.split(",") if s]
    if args.with_steps:  # for the step processes
        os.environ["STORE_SCALE_WITH_STEPS"] = "1"
    base = args.keep or Path(tempfile.mkdtemp(prefix="store-scale-"))
    import missionsim

    print(f"missionsim from {Path(missionsim.__file__).parent}"
          + (" (--sample)" if args.sample else "") + (" (--with-steps)" if args.with_steps else ""))
    print(f"{'runs':>9} {'step':>9} {'seconds':>9} {'cpu s':>8} {'load':>5} {'peak MB':>8} "
          f"{'disk MB':>8} {'files':>8}")
    try:
        for n in [int(float(x)) for x in args.runs.split(",")]:
            folder = base / f"n{n}"
            path = write_inputs(folder / "inputs", n, args.sample)
            out = folder / "out"
            for step in steps:
                proc = subprocess.run([sys.executable, __file__, "--one", step, str(path),
                                       str(out)], capture_output=True, text=True)
                if proc.returncode != 0:
                    print(f"{n:>9} {step:>9} failed: {proc.stderr.strip().splitlines()[-1:]}")
                    break
                result = json.loads(proc.stdout.strip().splitlines()[-1])
                disk, files = folder_size(out) if out.exists() else (0, 0)
                result.update(step=step, size=n, disk_mb=disk / 1e6, files=files)
                print(f"{result['runs']:>9} {step:>9} {result['seconds']:>9.2f} "
                      f"{result.get('cpu', float('nan')):>8.2f} "
                      f"{result.get('load', float('nan')):>5.1f} "
                      f"{result['peak_mb']:>8.0f} {disk / 1e6:>8.1f} {files:>8}"
                      + (f"  values {result['values_sha256']}" if "values_sha256" in result
                         else ""), flush=True)
                if args.json:
                    with args.json.open("a") as fh:
                        fh.write(json.dumps(result) + "\n")
            if not args.keep:
                shutil.rmtree(folder, ignore_errors=True)
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
