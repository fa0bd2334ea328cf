"""Helpers of the campaign tests: a tiny base scenario, campaign files, and row comparison."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent

#: A small, fast mission (10x8 random map): about 20 ms.
TINY_SCENARIO = """\
name = "tiny"
seed = 1
[map]
width = 10
height = 8
seed = 3
[vehicle]
start = [0, 0]
goal = [9, 7]
sensor_range = 3
[fault]
critical = 10000.0
"""

TWO_CASES = """\
[[case]]
name = "time"
"cost.w_time" = 1.0
[[case]]
name = "prognosis"
cost.w_time = 0.0
cost.w_prognosis = 1.0
"""


def write_campaign(folder: Path, body: str, name: str = "camp", replications: int = 3,
                   maps: int | None = 3, seed: int = 11, scenario: str = TINY_SCENARIO) -> Path:
    """Write ``base.toml`` and ``<name>.toml`` (with the given top-level keys and ``body``)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(scenario)
    head = [f'name = "{name}"', 'scenario = "base.toml"', f"seed = {seed}",
            f"replications = {replications}"]
    if maps:
        head.append(f"maps = {maps}")
    path = folder / f"{name}.toml"
    path.write_text("\n".join(head) + "\n" + body)
    return path


def comparable(runs: pd.DataFrame) -> pd.DataFrame:
    """The rows without the one column that may differ between identical runs."""
    return runs.drop(columns=["wall_time_s"]).reset_index(drop=True)


def assert_same_rows(a: pd.DataFrame, b: pd.DataFrame, check_dtype: bool = True) -> None:
    """Equal values, exactly (``check_dtype=False``: an int column may be float beside NaN)."""
    pd.testing.assert_frame_equal(comparable(a), comparable(b), check_exact=True,
                                  check_dtype=check_dtype)


def documented_noise_seed(master: int, replication: int) -> int:
    """The noise seed rule of docs/design.md (common random numbers), written out again."""
    state = np.random.SeedSequence(master, spawn_key=(0, replication)).generate_state(1, np.uint64)
    return int(state[0] >> np.uint64(1))


def documented_map_seed(master: int, map_index: int) -> int:
    state = np.random.SeedSequence(master, spawn_key=(1, map_index)).generate_state(1, np.uint64)
    return int(state[0] >> np.uint64(1))


def made_once(tmp_path_factory, name: str, make):
    """``make(folder)`` run once per test session, also when xdist's workers both ask for it
    (they share the parent of their base temporary folders): the first to ask makes it under a
    lock while the other waits, then both read what it returned (JSON: paths go as strings).
    For expensive read-only inputs, such as a comparison whose figures take most of a test's
    time; a failure in ``make`` fails every test that asks (nothing is recorded)."""
    import fcntl
    import json
    import os

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # shared by the workers of this session
    folder = root / f"made-once-{name}"
    done = root / f"made-once-{name}.json"
    with open(root / f"made-once-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            if folder.exists():
                raise RuntimeError(f"{folder}: made_once failed before in this session")
            folder.mkdir()
            tmp = done.with_suffix(".tmp")
            tmp.write_text(json.dumps(make(folder), default=str))
            tmp.replace(done)
    return json.loads(done.read_text())


@contextlib.contextmanager
def figures_laid_out_not_rendered() -> Iterator[None]:
    """For a test that reads what a report or a save writes beside its figures (tables, pages,
    file names) and not the images: every ``savefig`` lays its figure out as a save does
    (``draw_without_rendering``: every artist drawn, text measured, the layout engine run, so
    an error in drawing still fails the test) but rasterizes and encodes nothing, and writes an
    empty file under the figure's name.  Rasterizing and PNG encoding are about a third of a
    report's time; the tests that look at the images (``_looks_drawn``, the notebook's inline
    PNGs, the browser test) draw them in full."""
    import pytest
    from matplotlib.figure import Figure

    def savefig(fig, fname, **kwargs):
        fig.draw_without_rendering()
        if not hasattr(fname, "write"):
            with open(fname, "wb"):
                pass

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", savefig)
        yield
