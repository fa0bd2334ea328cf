"""Compile the built-in components' kernels ahead of a first run (``missionsim compile``).

numba compiles a kernel the first time a process calls it, for this machine's CPU, and keeps it
in its on-disk cache (``__pycache__`` beside missionsim's sources, or ``NUMBA_CACHE_DIR``);
every later process loads it from there.  A first run after an install therefore compiles what
its scenario uses: about 23 s of CPU for a paper-size mission here (docs/performance.md).
:func:`compile_kernels` does it ahead, in processes of their own that run small missions of the
built-in components (:data:`GROUPS`), each group in one process, so that two cores compile two
groups at once.  The groups share few kernels (the map's and the legs' kernels, which both
compile: the cache's writes are atomic); what a mission computes does not depend on whether its
kernels were compiled here or by the mission itself.

The test suite warms its cache the same way before its workers start (tests/conftest.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Where every group's missions drive: a small map, the fault far below its critical value.
BASE = {"name": "compile", "seed": 1, "map": {"width": 10, "height": 8, "seed": 3},
        "vehicle": {"start": [0, 0], "goal": [9, 7], "sensor_range": 3},
        "fault": {"critical": 10000.0}}

#: A cost with a prognosis weight: the one-call replan (with w_prognosis = 0 the pruned replan
#: usually decides alone, planning.pruning).
WEIGHTED = {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5}

#: The missions of each group: scenario overrides of :data:`BASE` with the ``field`` of
#: :func:`~missionsim.kernel.mission.run_mission` and whether the one-call replan splits its
#: plans over threads (as on large maps).  Group 0 is the one-call replan of the default
#: components (the corner graph, the EKF, the weighted cost), on one thread and on several: the
#: largest kernels; group 1 the pruned replan (a cost without a prognosis weight) over D* Lite's
#: field, and sampled unseen terrain; group 2 Field D* and the particle filter.  The groups go
#: out to the processes in this order, the next to the first process that is free.
GROUPS: tuple[tuple[tuple[dict, str, bool], ...], ...] = (
    (({"cost": WEIGHTED}, "auto", False), ({"cost": WEIGHTED}, "auto", True)),
    (({}, "incremental", False), ({"prognosis": {"unseen_terrain": "sampled"}}, "auto", False)),
    (({"planner": {"cost_to_go": "field_dstar"}}, "auto", False),
     ({"prognosis": {"method": "particle"}}, "auto", False)),
)


@dataclass(frozen=True)
class Compiled:
    """What :func:`compile_kernels` did: the groups, the processes and the wall seconds."""

    groups: int
    processes: int
    seconds: float


def warm_group(index: int) -> None:
    """Run group ``index``'s missions in this process (compiling or loading their kernels)."""
    from missionsim.config import scenario_from_mapping
    from missionsim.kernel.mission import run_mission
    from missionsim.planning import fused

    for overrides, field, threaded in GROUPS[index]:
        scenario = scenario_from_mapping({**BASE, **overrides}, f"compile group {index}")
        if not threaded:
            run_mission(scenario, field=field)
            continue
        one_thread = fused.work_threads
        fused.work_threads = lambda work: 2  # the threaded replan, whatever the map's size
        try:
            run_mission(scenario, field=field)
        finally:
            fused.work_threads = one_thread


def start_group(index: int, stderr: Any = subprocess.DEVNULL) -> subprocess.Popen:
    """Start :func:`warm_group` of group ``index`` in a process of its own (:func:`python`)."""
    return python(f"from missionsim.precompile import warm_group; warm_group({int(index)})",
                  stderr)


def python(code: str, stderr: Any = subprocess.DEVNULL) -> subprocess.Popen:
    """Start ``python -c code`` with this interpreter and this missionsim (its source folder
    first on the path), its standard output discarded and its standard error to ``stderr`` (a
    file, or a subprocess constant)."""
    root = str(Path(__file__).resolve().parents[1])
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    return subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": path},
                            stdout=subprocess.DEVNULL, stderr=stderr, text=True)


def compile_kernels(processes: int = 2) -> Compiled:
    """Compile (or load) every group's kernels, at most ``processes`` groups at once; a
    RuntimeError naming the group and its last line of error when one fails."""
    t0 = time.perf_counter()
    pending = list(range(len(GROUPS)))
    running: dict[int, tuple[subprocess.Popen, Any]] = {}
    try:
        while pending or running:
            while pending and len(running) < max(1, processes):
                index = pending.pop(0)
                err = tempfile.TemporaryFile(mode="w+")  # not a pipe: it never fills up
                running[index] = (start_group(index, stderr=err), err)
            time.sleep(0.05)
            for index, (proc, err) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[index]
                err.seek(0)
                text = err.read()
                err.close()
                if proc.returncode != 0:
                    last = text.strip().splitlines()[-1:] or [f"exit code {proc.returncode}"]
                    raise RuntimeError(f"compiling group {index} failed: {last[0]}")
    finally:
        for proc, err in running.values():
            proc.kill()
            proc.wait()
            err.close()
    return Compiled(len(GROUPS), min(max(1, processes), len(GROUPS)), time.perf_counter() - t0)


def is_compiled() -> bool:
    """Whether numba's cache holds the default components' replan kernel for this source (a
    proxy for the whole cache: it is the largest kernel, and the first a mission compiles)."""
    from missionsim.planning import fused

    cache = getattr(fused.replan_paris, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return isinstance(index, str) and os.path.exists(index)
