"""Missions per second of a campaign of paper-size missions, start-up included.

    python bench/campaign_rate.py [--missions 200] [--workers 2] [--executor process] [--repeat 1]

Writes a campaign of the four Table-1 weight sets on paper-size random maps (20x16, one map per
replication, scenarios/table1_base.toml) into a temporary folder and times the whole command
``missionsim campaign FILE --workers N --quiet`` as a fresh process, from its start (Python
start-up, imports, validation, worker start-up) to its exit (runs.parquet and summary.csv
written).  Prints missions per second (the median over ``--repeat`` campaigns); the target
(docs/performance.md) is at least 20 with 2 workers.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
CASES = {"s1-time": (1.0, 0.0, 0.0), "s2-terrain": (0.0, 1.0, 0.0),
         "s3-prognosis": (0.0, 0.0, 1.0), "s4-weighted": (0.2, 0.3, 0.5)}


def campaign_text(missions: int) -> str:
    reps = max(1, missions // len(CASES))
    lines = ['name = "bench"', f'scenario = "{(ROOT / "scenarios/table1_base.toml").as_posix()}"',
             "seed = 4", f"replications = {reps}", f"maps = {reps}"]
    for name, (wt, wd, wp) in CASES.items():
        lines += ["[[case]]", f'name = "{name}"', f'"cost.w_time" = {wt}',
                  f'"cost.w_terrain" = {wd}', f'"cost.w_prognosis" = {wp}']
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--executor", default="process", choices=["process", "dask"])
    ap.add_argument("--repeat", type=int, default=1, help="campaigns to time (the median is shown)")
    args = ap.parse_args()
    results = [_one(args) for _ in range(max(1, args.repeat))]
    walls = sorted(r[0] for r in results)
    wall, runs = results[[r[0] for r in results].index(walls[len(walls) // 2])]
    n = len(runs)
    busy = runs.wall_time_s.sum()
    print(f"command         missionsim campaign <{n} paper-size missions> --workers "
          f"{args.workers} --executor {args.executor} --quiet")
    print(f"missions        {n} ({(runs.status == 'ok').sum()} ok)")
    if len(walls) > 1:
        print(f"campaigns       {len(walls)}: {', '.join(f'{w:.2f}' for w in walls)} s")
    print(f"wall time       {wall:.2f} s (start-up included{', median' if len(walls) > 1 else ''})")
    print(f"mission time    {1000 * runs.wall_time_s.median():.1f} ms median in the workers, "
          f"{busy:.1f} s in all")
    print(f"missions/s      {n / wall:.1f}")


def _one(args) -> tuple[float, pd.DataFrame]:
    """Time one campaign as a fresh process; returns (wall seconds, its runs table)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(campaign_text(args.missions))
        cmd = [sys.executable, "-m", "missionsim", "campaign", str(path), "--workers",
               str(args.workers), "--executor", args.executor, "--quiet", "--out",
               str(Path(tmp) / "out")]
        t0 = time.perf_counter()
        # from the temporary folder: `python -m` puts the working folder first on the path,
        # which would shadow a PYTHONPATH tree with a checkout's own missionsim
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            sys.exit(f"campaign failed ({proc.returncode}):\n{proc.stderr}")
        return wall, pd.read_parquet(Path(tmp) / "out" / "runs.parquet")


if __name__ == "__main__":
    main()
