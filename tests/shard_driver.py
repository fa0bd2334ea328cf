"""Run the missionsim command line with shards of 3 runs and a SIGKILL at one point of a
shard's publication (tests/test_campaign_shards.py).

``python tests/shard_driver.py POINT ARGV...``: POINT is one of

* ``mid-shard``: the first shard's temp file is half written;
* ``before-index``: the first shard is renamed into place, the index is not written;
* ``before-cleanup``: the first shard is in the index, the records it packed are still in
  ``runs/`` (a resume that packs the records of a folder of format 3);
* ``after-steps-shard``: with ``--steps``, the first steps shard is in place, its record
  shard is not written;
* ``per-run-steps``: no kill; with ``--steps``, the store writes steps as the store before
  steps shards did (a steps file per run, shards without steps shards);
* ``none``: no kill (shards of 3 runs only).

With ``--steps`` the steps shard is the first parquet file a publication writes, so
``mid-shard`` cuts it (and ``before-index`` leaves it and the record shard uncommitted).

Records never wait too long (``FLUSH_SECONDS``): a shard is written every 3 runs, however
slowly the machine runs them.
"""

from __future__ import annotations

import json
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
        _kill_after(shards, "write_index", kill)
    elif point == "after-steps-shard":
        from missionsim.campaign import steps

        _kill_after(steps, "write_shard", kill)
    elif point == "per-run-steps":
        _store_before_steps_shards(store)
    return cli(argv)


def _kill_after(module, name, kill):
    """``module.name`` runs as before, then ``kill()``."""
    real = getattr(module, name)

    def then_kill(*args, **kwargs):
        real(*args, **kwargs)
        kill()
    setattr(module, name, then_kill)


def _store_before_steps_shards(store):
    """``RunStore.write`` and ``flush`` as the store of commit 3433d77 wrote steps: every
    run's steps file at once, named by its record's digest, and shards without steps shards."""
    from missionsim.campaign import shards, steps
    from missionsim.campaign.records import seal
    from missionsim.outputs import atomic_write_parquet

    def write(self, record):
        frame = steps.steps_frame(record) if self.steps and record.steps is not None else None
        digest = None if frame is None else atomic_write_parquet(
            frame, self.steps_dir / f"{record.index:06d}.parquet")
        data = json.loads(json.dumps(record.to_json(), default=json_default))
        if not self.waiting:
            self.waiting_since = 0.0
        self.waiting.append((seal({**data, "steps": digest}, self.campaign.fingerprint), None))
        if len(self.waiting) >= shards.SHARD_RUNS:
            self.flush()

    def flush(self):
        waiting, self.waiting = self.waiting, []
        if len(waiting) >= shards.SHARD_RUNS:
            shards.publish(self.out, self.campaign, self.shards, [r for r, _ in waiting])
            return
        for sealed, _ in waiting:
            atomic_write_text(self.runs_dir / f"{sealed['index']:06d}.json",
                              json.dumps(sealed, default=json_default) + "\n")
            self.found[sealed["index"]] = sealed

    from missionsim.outputs import atomic_write_text, json_default

    store.RunStore.write, store.RunStore.flush = write, flush


if __name__ == "__main__":
    sys.exit(main())
