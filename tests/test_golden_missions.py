"""The paper's four scenarios plan today what the golden records say.

``tests/data/golden_paper_missions.json`` holds the plans and summaries of two noise seeds of
each scenario under the default model (the fault held at its floor 0), written by
``tests/data/make_golden.py``; ``golden_paper_missions_unbounded.json`` the same missions as
computed before the floor existed (commit 61d8fb2), which ``fault.bounded = false`` (the paper's
literal, unbounded equation) must still reproduce.  Decisions must be identical; numbers equal
to rounding (compiled kernels may reorder floating-point operations).  A deliberate change of
the model regenerates the default record and says why in the commit, with the old and new
numbers side by side (docs/results.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import missionsim

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
DECISIONS = ["x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
             "feasible", "mode"]
RECORDS = {"default": ({}, json.loads((DATA / "golden_paper_missions.json").read_text())),
           "unbounded": ({"fault.bounded": False},
                         json.loads((DATA / "golden_paper_missions_unbounded.json").read_text()))}
CASES = [(name, run) for name, (_, record) in RECORDS.items() for run in record["runs"]]


@pytest.mark.parametrize("record,run", CASES,
                         ids=[f"{n}-{r['scenario']}-{r['seed']}" for n, r in CASES])
def test_paper_missions_match_the_golden_record(record, run):
    overrides = RECORDS[record][0]
    sc = missionsim.load_scenario(ROOT / "scenarios" / "paper" / f"{run['scenario']}.toml")
    result = missionsim.run_mission(sc.replace(**overrides) if overrides else sc, seed=run["seed"])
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


def test_the_floor_changes_the_missions_that_went_negative():
    """The two records differ where the unbounded fault went below zero (and stayed there)."""
    old = {(r["scenario"], r["seed"]): r["summary"] for r in RECORDS["unbounded"][1]["runs"]}
    new = {(r["scenario"], r["seed"]): r["summary"] for r in RECORDS["default"][1]["runs"]}
    negative = [k for k, s in old.items() if s["fault_eom_true"] < 1.0]
    assert negative and all(new[k]["fault_eom_true"] > 1.0 for k in negative)
    assert all(s["fault_eom_true"] >= 0.0 for s in new.values())
