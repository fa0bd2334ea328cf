"""The paper's four scenarios plan today what they planned before the speed work.

``tests/data/golden_paper_missions.json`` holds the plans and summaries of two noise seeds of
each scenario as computed by missionsim before the compiled-window, rates-memo and 4-ary-heap
work (commit 61d8fb2).  Decisions must be identical; numbers equal to rounding (compiled kernels
may reorder floating-point operations).  A deliberate change of the model regenerates the file
and says why in the commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import missionsim

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = json.loads((ROOT / "tests" / "data" / "golden_paper_missions.json").read_text())
DECISIONS = ["x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
             "feasible"]


@pytest.mark.parametrize("run", GOLDEN["runs"], ids=lambda r: f"{r['scenario']}-{r['seed']}")
def test_paper_missions_match_the_golden_record(run):
    sc = missionsim.load_scenario(ROOT / "scenarios" / "paper" / f"{run['scenario']}.toml")
    result = missionsim.run_mission(sc, seed=run["seed"])
    for column, want in run["plans"].items():
        got = result.plans[column].tolist()
        if column in DECISIONS:
            assert got == want, column
        else:
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12, err_msg=column)
    for key, want in run["summary"].items():
        got = result.summary[key]
        if isinstance(want, float):
            assert got == pytest.approx(want, rel=1e-9, abs=1e-12), key
        else:
            assert got == want, key
