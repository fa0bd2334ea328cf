"""Run the missionsim command line with a SIGKILL of the campaign process at one point.

``python tests/fault_driver.py POINT N ARGV...``: POINT is one of

* ``first-record``: after the manifest, when the first record is to be written;
* ``before-record``: when the N-th record is to be written (its steps file is already written);
* ``mid-record``: the N-th record's temp file is written, its rename not done;
* ``assembly``: every record is written, runs.parquet is to be written;
* ``summary``: runs.parquet is written, summary.csv is to be written.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path


def main() -> int:
    point, n, *argv = sys.argv[1:]
    from missionsim.campaign import runner, store
    from missionsim.cli import main as cli

    records = []

    def nth_record(path: Path) -> bool:
        records.extend([path] if path.parent.name == "runs" and path.suffix == ".json" else [])
        return len(records) >= int(n) and records[-1] == path

    # point -> (module, function, which argument is the path, when to kill)
    points = {
        "first-record": (store.RunStore, "write", 1, lambda path: True),
        "before-record": (store, "atomic_write_text", 0, nth_record),
        "mid-record": (os, "replace", 1, nth_record),
        "assembly": (store, "atomic_write_parquet", 1, lambda p: p.name == "runs.parquet"),
        "summary": (runner, "atomic_write_text", 0, lambda p: p.name == "summary.csv"),
    }
    owner, name, which, when = points[point]
    real = getattr(owner, name)

    def killing(*args, **kwargs):
        if when(Path(str(args[which]))):
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*args, **kwargs)
    setattr(owner, name, killing)
    return cli(argv)


if __name__ == "__main__":
    sys.exit(main())
