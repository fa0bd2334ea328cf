"""What a run imports: only what the scenario uses.  ``missionsim run`` writes its parquet
files through pyarrow alone (no pandas), and those files read back as the DataFrames pandas
would have written."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from campaign_kit import TINY_SCENARIO

from missionsim.outputs import arrow_table, atomic_write_parquet


def test_an_arrow_table_reads_back_as_the_frame_pandas_writes(tmp_path):
    rng = np.random.default_rng(5)
    columns = {"f": rng.normal(size=7), "i": rng.integers(-5, 5, size=7),
               "b": rng.random(7) < 0.5, "s": np.array(["belief", "", "sampled", "é", "a",
                                                         "bb", "ccc"]),
               "nan": np.array([np.nan, 1.0, np.inf, -0.0, 2.0, 3.0, 4.0])}
    atomic_write_parquet(arrow_table(columns), tmp_path / "arrow.parquet")
    atomic_write_parquet(pd.DataFrame(columns), tmp_path / "pandas.parquet")
    got, want = (pd.read_parquet(tmp_path / f"{n}.parquet") for n in ("arrow", "pandas"))
    pd.testing.assert_frame_equal(got, want)
    assert (pq.read_schema(tmp_path / "arrow.parquet").types
            == pq.read_schema(tmp_path / "pandas.parquet").types)


def test_a_mission_written_without_pandas_reads_back_as_its_frames(tmp_path):
    """A mission run and written in a fresh interpreter imports neither pandas nor matplotlib;
    its files hold its steps and plans DataFrames."""
    (tmp_path / "s.toml").write_text(TINY_SCENARIO)
    code = textwrap.dedent(f"""
        import sys
        from missionsim.config import load_scenario
        from missionsim.kernel.mission import run_mission
        from missionsim.mission_files import write_mission
        result = run_mission(load_scenario({str(tmp_path / "s.toml")!r}))
        write_mission(result, {str(tmp_path / "out")!r})
        heavy = sorted(m for m in ("pandas", "matplotlib") if m in sys.modules)
        assert not heavy, heavy
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    from missionsim.config import load_scenario
    from missionsim.kernel.mission import run_mission
    from missionsim.mission_files import read_mission

    result = run_mission(load_scenario(tmp_path / "s.toml"))
    _, steps, plans = read_mission(tmp_path / "out")
    pd.testing.assert_frame_equal(steps, result.steps)
    pd.testing.assert_frame_equal(plans, result.plans)


def test_every_cost_to_go_strategy_is_found_by_name():
    from missionsim.planning.fields.base import CostToGo
    from missionsim.planning.step import STRATEGIES, strategy_class

    classes = {key: strategy_class(*key) for key in STRATEGIES}
    assert all(issubclass(c, CostToGo) for c in classes.values())
    assert len(set(classes.values())) == len(STRATEGIES) == 6
