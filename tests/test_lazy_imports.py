"""What a run imports: only what the scenario uses.  ``missionsim run`` writes its parquet
files through pyarrow alone (no pandas), and those files read back as the DataFrames pandas
would have written.  A paper mission imports none of scipy's special functions, statistics
or image labelling, nor filterpy, and builds none of the filters' compiled loops (its
model's binding, loaded from numba's cache, is all it calls)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from campaign_kit import TINY_SCENARIO

from missionsim.health.base import normal_cdf, normal_quantile
from missionsim.health.calibration import normal_cdf as calibration_cdf
from missionsim.outputs import arrow_table, atomic_write_parquet

ROOT = Path(__file__).resolve().parents[1]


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


def _this_tree_env() -> dict:
    """The environment of a child that imports this tree and its plugins (``plugins/*``) ahead
    of any installed copy."""
    paths = [str(ROOT), *map(str, sorted((ROOT / "plugins").glob("missionsim-*")))]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*paths, env.get("PYTHONPATH", "")])
    return env


def test_a_paper_run_imports_only_what_it_uses(tmp_path):
    """``missionsim run`` of a paper scenario (a random map, the EKF, the Paris law) in a
    fresh interpreter: no pandas, matplotlib, scipy.special, scipy.stats, scipy.ndimage or
    filterpy; of the health kernels, the Paris law's only, and none of the filters' loops."""
    scenario = ROOT / "scenarios" / "paper" / "s4_weighted.toml"
    code = textwrap.dedent(f"""
        import sys
        from missionsim.cli import main
        code = main(["run", {str(scenario)!r}, "--out", {str(tmp_path / "out")!r}])
        assert code == 0, code
        unused = ("pandas", "matplotlib", "scipy.special", "scipy.stats", "scipy.ndimage",
                  "filterpy", "missionsim.health.exponential_kernels")
        heavy = sorted(m for m in unused if m in sys.modules)
        assert not heavy, heavy
        assert "missionsim.health.paris_kernels" in sys.modules  # the test can fail
        from missionsim.health import filter_kernels
        built = sorted(n for n in filter_kernels._LOOPS if n in vars(filter_kernels))
        assert not built, built
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_this_tree_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "out" / "plans.parquet").is_file()


def test_filterpy_is_imported_for_its_implementation_only():
    """The EKF prognoser imports filterpy when the scenario asks for it
    (``prognosis.implementation = "filterpy"``), and not otherwise."""
    code = textwrap.dedent("""
        import sys
        import missionsim
        from missionsim.health.ekf import EKFPrognoser
        from missionsim.health.paris import ParisLaw
        for implementation in ("compiled", "filterpy"):
            sc = missionsim.load_scenario({"name": "e", "prognosis": {
                "implementation": implementation}})
            EKFPrognoser(ParisLaw(sc.fault), sc)
            print(implementation, "filterpy" in sys.modules)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_this_tree_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["compiled", "False", "filterpy", "True"]


def test_the_scalar_normal_functions_are_scipy_s_within_rounding():
    from scipy.special import ndtr, ndtri

    rng = np.random.default_rng(3)
    z = np.concatenate([rng.normal(0.0, 3.0, 4000), np.linspace(-38.0, 38.0, 4001),
                        [0.0, -0.0, np.inf, -np.inf]])
    want = ndtr(z)
    got = np.array([normal_cdf(x) for x in z])
    np.testing.assert_allclose(got, want, rtol=0.0, atol=2.3e-16)
    np.testing.assert_allclose(calibration_cdf(z), want, rtol=0.0, atol=2.3e-16)
    tail = (z < -5.0) & (want > 1e-300)  # far below the mean (no subnormals): relative error
    np.testing.assert_allclose(got[tail], want[tail], rtol=1e-10)
    assert math.isnan(calibration_cdf(math.nan)) and calibration_cdf(0.0) == 0.5
    p = np.concatenate([rng.random(4000), np.linspace(1e-300, 1e-3, 500), 1.0 - np.logspace(
        -16, -3, 200), [0.5, 0.9, 0.95, 0.975, 0.99]])
    p = p[(p > 0.0) & (p < 1.0)]
    got_q = np.array([normal_quantile(x) for x in p])
    np.testing.assert_allclose(got_q, ndtri(p), rtol=3e-15, atol=1e-300)
    assert normal_quantile(0.0) == -math.inf and normal_quantile(1.0) == math.inf
    assert math.isnan(normal_quantile(1.5)) and math.isnan(normal_quantile(math.nan))
