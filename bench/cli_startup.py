"""Wall time of ``missionsim --help`` (interpreter start-up included), median of N runs.

    python bench/cli_startup.py [--repeat N]

The command line imports what a command needs when it runs, so --help pays for Python, argparse
and missionsim's own small modules only.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    exe = shutil.which("missionsim")
    cmd = [exe, "--help"] if exe else [sys.executable, "-m", "missionsim.cli", "--help"]
    times = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t)
    print(f"missionsim --help: median {statistics.median(times) * 1000:.0f} ms, "
          f"min {min(times) * 1000:.0f} ms over {args.repeat} runs")


if __name__ == "__main__":
    main()
