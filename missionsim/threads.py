"""How many threads a compiled kernel may use for a batch of work.

Large batches (a replan on a million-cell map) split their independent plans over the numba
threads; small ones (a paper-size replan, campaign workers) stay on one thread, where thread
start-up would cost more than it saves.  ``MISSIONSIM_THREADS`` caps the count (campaign workers
set it to 1: the workers already use the cores).
"""

from __future__ import annotations

import numba

from missionsim.environment import thread_cap

#: Below this many plan-ticks a batch runs on one thread.
MIN_PARALLEL_WORK = 200_000


def work_threads(work: int) -> int:
    """Threads for a batch of ``work`` plan-ticks (1 unless the batch is large)."""
    if work < MIN_PARALLEL_WORK:
        return 1
    available = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    cap = thread_cap()
    threads = available if cap is None else cap
    return max(1, min(threads, available))
