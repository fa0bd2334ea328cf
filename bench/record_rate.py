"""Records a campaign's process stores per second, without missions.

    python bench/record_rate.py [--runs 1000]

Builds the benchmark campaign of ``bench/campaign_rate.py`` (``--runs`` paper-size runs), runs
its first mission once, and writes that record under the identity of every run through the
campaign store (``RunStore.open(...).write``, as a campaign's process does with the records its
workers send) into a fresh temporary folder, then assembles ``runs.parquet``.  Prints the
records per second of the writes and the seconds with the assembly: the most missions per
second a campaign can store, whatever its workers do (docs/performance.md, round 4).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import campaign_rate  # noqa: E402

from missionsim.campaign import store  # noqa: E402
from missionsim.campaign.spec import load_campaign  # noqa: E402
from missionsim.campaign.worker import Job, execute, prepare  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(campaign_rate.campaign_text(args.runs))
        campaign = load_campaign(path)
        job = Job.here(campaign.base, False)
        prepare(job)
        first = execute(campaign.runs[0], job)
        records = [dataclasses.replace(first, index=s.index, run_id=s.run_id, case=s.case,
                                       replication=s.replication, seed=s.seed,
                                       overrides=dict(s.overrides))
                   for s in campaign.runs]
        t0 = time.perf_counter()
        with store.RunStore.open(Path(tmp) / "out", campaign) as st:
            for record in records:
                st.write(record)
            t1 = time.perf_counter()
            st.assemble()
        t2 = time.perf_counter()
    print(f"records         {len(records)}")
    print(f"writes          {t1 - t0:.2f} s ({len(records) / (t1 - t0):.0f} records/s)")
    print(f"with assembly   {t2 - t0:.2f} s")


if __name__ == "__main__":
    main()
