"""The studies of docs/results.md (scenarios/studies/): each is a valid campaign anyone can
rerun, study (b)'s p1 values are the rescaling its script computes, studies (e)-(g) report on
maps other than the tuning campaign's, and study (f)'s script counts coverage as its
definition says."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from missionsim.campaign import load_campaign

STUDIES = Path(__file__).resolve().parents[1] / "scenarios" / "studies"


@pytest.mark.parametrize("name", ["table1", "payoff", "success", "knowledge", "mismatch",
                                  "calibration", "honesty"])
def test_every_study_is_a_valid_campaign(name):
    camp = load_campaign(STUDIES / f"{name}.toml")
    assert camp.maps == 50 and camp.common_random_numbers
    assert len(camp.runs) >= 800


def test_payoff_p1_is_the_documented_rescaling():
    """p1(p3) keeps the terrain-optimal planner's median damage at the paper's on the study's
    50 maps (250 missions): the file holds the script's values, and the paper's 5e-5 at p3 = 3."""
    spec = importlib.util.spec_from_file_location("payoff_p1", STUDIES / "payoff_p1.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    camp = load_campaign(STUDIES / "payoff.toml")
    in_file = dict(zip(camp.sweep["fault.p3"], camp.sweep["fault.p1"]))
    assert in_file[3] == 5e-5
    assert module.rescaled_p1() == in_file


def _module(name):
    spec = importlib.util.spec_from_file_location(name, STUDIES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["calibration", "honesty"])
def test_the_calibration_studies_draw_other_maps_and_use_the_calibrated_prognosis(name):
    """Studies (e) and (g) report on maps of their own seed, not on scenarios/mc.toml's, and
    each has a case with the conformal calibration and one with the paper's prognosis."""
    camp = load_campaign(STUDIES / f"{name}.toml")
    tuning = load_campaign(STUDIES.parent / "mc.toml")
    assert not {r.overrides["map.seed"] for r in camp.runs} & {r.overrides["map.seed"]
                                                              for r in tuning.runs}
    modes = {r.overrides.get("prognosis.unseen_terrain", "belief") for r in camp.runs}
    assert {"belief", "conformal"} <= modes


def test_mismatch_draws_other_maps_than_the_tuning_campaign():
    """Study (f) reports on maps of its own seed, not on scenarios/mc.toml's (the tuning maps)."""
    camp = load_campaign(STUDIES / "mismatch.toml")
    tuning = load_campaign(STUDIES.parent / "mc.toml")
    assert camp.seed != tuning.seed
    assert not {r.overrides["map.seed"] for r in camp.runs} & {r.overrides["map.seed"]
                                                              for r in tuning.runs}
    ratios = sorted({r.overrides["truth.fault.p1"] / camp.base.fault.p1 for r in camp.runs})
    assert ratios == pytest.approx([0.5, 1, 2, 3])


def test_mismatch_coverage_is_the_share_at_or_below_the_fvar_by_map():
    """A hand-made set of missions: coverage counts fault_eom_true <= FVaR95 (a tie covers), the
    intervals have the map as the unit, success counts goal_reached at the binding critical."""
    import numpy as np
    import pandas as pd

    mismatch = _module("mismatch")
    rows = pd.DataFrame({
        "case": ["ekf"] * 6, "weights": ["s1"] * 6, "truth_p1": [1e-4] * 6,
        "critical": [1e6, 1e6, 1e6, 1e6, 1000.0, 1000.0], "map": [0, 0, 1, 1, 0, 1],
        "outcome": ["goal_reached"] * 5 + ["end_of_life"], "accomplished": [1, 1, 1, 1, 1, 0.5],
        "mission_time": [90.0] * 6, "fault_eom_true": [10.0, 20.0, 30.0, 40.0, 50.0, 1000.0],
        "replans": [5] * 6, "fvar_first": [10.0, 10.0, 50.0, 50.0, 60.0, 900.0],
        "fvar_mid": [5.0, 30.0, 35.0, 35.0, 60.0, 900.0]})
    table = mismatch.study_table(rows, 5e-5)
    assert len(table) == 1
    r = table.iloc[0]
    assert r["truth p1 / p1"] == 2.0 and r["missions"] == 4
    assert r["coverage first"][0] == 0.75  # 10 <= 10 covers, 20 > 10 does not
    assert r["coverage mid"][0] == 0.5
    # the intervals are the campaign's, with the map as the unit (never a point)
    from missionsim.campaign.intervals import mean_ci, proportion_ci

    assert r["coverage first"][1:] == proportion_ci(np.array([1, 0, 1, 1], bool), [0, 0, 1, 1])
    assert 0.0 <= r["coverage mid"][1] < 0.5 < r["coverage mid"][2] <= 1.0
    end = mean_ci(np.array([10.0, 20.0, 30.0, 40.0]), np.array([0, 0, 1, 1]))
    assert r["end fault"] == (end.mean, end.low, end.high)
    assert r["success"][0] == 0.5 and r["accomplished"][0] == 0.75
    assert r["median FVaR/true (mid)"] == pytest.approx(float(pd.Series(
        [0.5, 1.5, 35 / 30, 35 / 40]).median()))


def test_the_design_studies_fly_their_designs_on_untuned_maps():
    """Studies (h) and (i): the weight simplex at 0.1 with and without a binding critical
    fault, and the Sobol' design over five keys for s3 and s4 (the full file and the smaller
    one docs/results.md reports, the same but for N and the maps); on maps of their own seeds,
    none of the tuning campaigns' (2011, 1616)."""
    from missionsim.campaign.seeds import map_seed

    weights = load_campaign(STUDIES / "weights.toml", expand_runs=False)
    assert weights.design.method == "simplex" and weights.design.step == 0.1
    assert weights.design_cases == ("no-limit", "critical-150") and len(weights.cases) == 132
    full = load_campaign(STUDIES / "sensitivity.toml", expand_runs=False)
    small = load_campaign(STUDIES / "sensitivity_small.toml", expand_runs=False)
    assert full.design_cases == small.design_cases == ("s3", "s4")
    assert full.design.keys == small.design.keys and len(full.design.keys) == 5
    assert (full.design.N, small.design.N) == (256, 64)
    tuned = {map_seed(m, i) for m in (2011, 1616) for i in range(50)}
    for camp in (weights, full, small):
        assert camp.common_random_numbers and camp.maps
        assert not {map_seed(camp.seed, i) for i in range(camp.maps)} & tuned
