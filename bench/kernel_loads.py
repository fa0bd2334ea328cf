"""What one ``missionsim run`` spends on numba: each kernel's load from the compiled cache, or
its compilation when the cache is cold, in CPU and wall seconds.

    python bench/kernel_loads.py [SCENARIO] [--cold]

Runs the mission in this process (``missionsim.cli.main``, its files in a temporary folder)
and prints one line per kernel numba loaded or compiled, then the totals beside the process's
CPU time since start-up (the interpreter's own start is not in it).  The first load of a
process includes numba's one-time set-up of its target (its registries, and the scipy.linalg
import that numba.np.arraymath makes): most of that line is not the kernel's.  ``--cold``: an empty
numba cache (``NUMBA_CACHE_DIR``, set before numba is imported), so every kernel compiles;
the lines are then the compilations of missionsim's own functions (numba's compile event, the
nested ones inside their callers' times).  The tree measured is the one ``import missionsim``
finds (``PYTHONPATH`` selects it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios/paper/s4_weighted.toml"))
    ap.add_argument("--cold", action="store_true", help="an empty numba cache: compile all")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.cold:
            os.environ["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba")
        c0 = time.process_time()
        rows = _watch(args.cold)
        numba_import = time.process_time() - c0
        from missionsim.cli import main as cli

        with open(os.devnull, "w") as quiet, contextlib.redirect_stdout(quiet):
            code = cli(["run", args.scenario, "--out", os.path.join(tmp, "out")])
        total = time.process_time() - c0
    for cpu, wall, name, what in rows:
        print(f"{cpu * 1000:8.1f} ms CPU {wall * 1000:8.1f} ms wall  {what:7} {name}")
    kind = "compiled" if args.cold else "loaded"
    print(f"{len(rows)} kernels {kind}: {sum(r[0] for r in rows):.3f} s CPU; numba's import "
          f"{numba_import:.3f} s; the process {total:.3f} s CPU (exit code {code})")


def _watch(cold: bool) -> list[tuple[float, float, str, str]]:
    """Import numba and record each cache load (warm) or each compilation of a missionsim
    function (cold) into the list returned, as (CPU s, wall s, function, what)."""
    rows: list[tuple[float, float, str, str]] = []
    if cold:
        from numba.core import event

        class Compiles(event.Listener):
            def on_start(self, ev: event.Event) -> None:
                ev.data["t0"] = (time.process_time(), time.perf_counter())

            def on_end(self, ev: event.Event) -> None:
                c0, w0 = ev.data["t0"]
                fn = ev.data["dispatcher"].py_func
                if fn.__module__.startswith("missionsim"):
                    rows.append((time.process_time() - c0, time.perf_counter() - w0,
                                 f"{fn.__module__}.{fn.__qualname__}", "compile"))

        event.register("numba:compile", Compiles())
        return rows
    from numba.core import caching

    load = caching.Cache.load_overload

    def timed(self: caching.Cache, sig: object, target_context: object) -> object:
        c0, w0 = time.process_time(), time.perf_counter()
        out = load(self, sig, target_context)
        fn = self._py_func
        rows.append((time.process_time() - c0, time.perf_counter() - w0,
                     f"{fn.__module__}.{fn.__qualname__}", "load" if out is not None else "miss"))
        return out

    caching.Cache.load_overload = timed  # type: ignore[method-assign]
    return rows


if __name__ == "__main__":
    sys.exit(main())
