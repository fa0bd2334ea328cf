"""Run the missionsim command line with shards of 3 runs and a SIGKILL at one point of a
shard's publication (tests/test_campaign_shards.py).

``python tests/shard_driver.py POINT ARGV...``: POINT is one of

* ``mid-shard``: the first shard's temp file is half written;
* ``before-index``: the first shard is renamed into place, the index is not written;
* ``before-cleanup``: the first shard is in the index, the records it packed are still in
  ``runs/`` (a resume that packs the records of a folder of format 3);
* ``none``: no kill (shards of 3 runs only).

Records never wait too long (``FLUSH_SECONDS``): a shard is written every 3 runs, however
slowly the machine runs them.
"""

from __future__ import annotations

import os
import signal
import sys


def main() -> int:
    point, *argv = sys.argv[1:]
    from missionsim.campaign import shards, store
    from missionsim.cli import main as cli

    shards.SHARD_RUNS = 3
    store.FLUSH_SECONDS = 1e9  # a shard every 3 runs however slow they are
    kill = lambda: os.kill(os.getpid(), signal.SIGKILL)  # noqa: E731
    if point == "mid-shard":
        import pyarrow.parquet as pq

        real_write = pq.write_table

        def half(table, path, **kwargs):
            real_write(table, path, **kwargs)
            with open(path, "r+b") as fh:
                fh.truncate(os.path.getsize(path) // 2)
            kill()
        pq.write_table = half  # the shards are the only parquet files written before
    elif point == "before-index":
        shards.write_index = lambda *args, **kwargs: kill()
    elif point == "before-cleanup":

        real = shards.write_index

        def then_kill(*args, **kwargs):
            real(*args, **kwargs)
            kill()
        shards.write_index = then_kill
    return cli(argv)


if __name__ == "__main__":
    sys.exit(main())
