"""The studies of docs/results.md (scenarios/studies/): each is a valid campaign anyone can
rerun, and study (b)'s p1 values are the rescaling its script computes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from missionsim.campaign import load_campaign

STUDIES = Path(__file__).resolve().parents[1] / "scenarios" / "studies"


@pytest.mark.parametrize("name", ["table1", "payoff", "success", "knowledge"])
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
