"""Wall time of a warm ``missionsim run`` of a paper scenario, as a fresh process each time.

    python bench/run_wall.py [SCENARIO] [--repeat N] [--importtime] [--cold [--compile]]

Runs ``python -m missionsim run SCENARIO --out TMP`` once to warm the compiled cache, then N
times (default 7), and prints the median and the range of the wall times (interpreter start-up,
imports, the mission and its files) and the median CPU time.  ``--importtime`` also prints the heaviest top-level
imports of one more run (``python -X importtime``).  ``--cold``: the first run after a fresh
install instead, each run with an empty numba cache of its own (``NUMBA_CACHE_DIR``) and no
warm-up; ``--cold --compile``: each empty cache first filled by ``missionsim compile`` (timed
apart), then the run.  The tree run is the one ``python -m missionsim`` imports
(``PYTHONPATH`` selects it: the runs start in a temporary folder, not in a checkout).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios/paper/s4_weighted.toml"))
    ap.add_argument("--compile", action="store_true",
                    help="with --cold: run `missionsim compile` into each empty cache first and "
                         "time the run after it")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--importtime", action="store_true")
    ap.add_argument("--cold", action="store_true",
                    help="each run with an empty numba cache (the first run after an install)")
    args = ap.parse_args()
    args.scenario = str(Path(args.scenario).resolve())
    compile_times: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        def run(i: int, *flags: str, command: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
            cmd = [sys.executable, *flags, "-m", "missionsim", *(command or (
                "run", args.scenario, "--out", os.path.join(tmp, f"m{i}")))]
            env = dict(os.environ)
            if args.cold:
                env["NUMBA_CACHE_DIR"] = os.path.join(tmp, f"numba{i}")
            # from the temporary folder: `python -m` puts the working folder first on the path,
            # which would shadow the PYTHONPATH tree with a checkout's own missionsim
            return subprocess.run(cmd, check=True, capture_output=True, text=True, env=env,
                                  cwd=tmp)

        if not args.cold:
            run(0)  # warm-up: the compiled cache
        times, cpu = [], []
        for i in range(args.repeat):
            if args.cold and args.compile:
                t0 = time.perf_counter()
                run(i + 1, command=("compile",))
                compile_times.append(time.perf_counter() - t0)
            c0 = _child_cpu()
            t0 = time.perf_counter()
            run(i + 1)
            times.append(time.perf_counter() - t0)
            cpu.append(_child_cpu() - c0)
        print(f"missionsim run {Path(args.scenario).name}{' (cold cache)' if args.cold else ''}: median {statistics.median(times):.2f} s,"
              f" {min(times):.2f}-{max(times):.2f} s wall over {args.repeat} runs; CPU (user +"
              f" system) median {statistics.median(cpu):.2f} s")
        if compile_times:
            print(f"  each after `missionsim compile` into its empty cache: median "
                  f"{statistics.median(compile_times):.1f} s, {min(compile_times):.1f}-"
                  f"{max(compile_times):.1f} s wall")
        if args.importtime:
            _print_imports(run(args.repeat + 1, "-X", "importtime").stderr)


def _child_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far: on a loaded machine
    it moves less than the wall time."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _print_imports(stderr: str, top: int = 12) -> None:
    """The heaviest imports made at the top level (not by another import), cumulative."""
    rows = []
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        _, cum, name = line.split(":", 1)[1].split("|")
        if not name.startswith(" ") or name.startswith("  "):
            continue  # only the imports at depth 0
        rows.append((int(cum), name.strip()))
    for cum, name in sorted(rows, reverse=True)[:top]:
        print(f"  {cum / 1000:7.0f} ms  {name}")


if __name__ == "__main__":
    main()
