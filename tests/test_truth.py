"""``[truth]``: fault-model parameters that hold for the ground truth only.

Oracles: the deterministic Paris recursion recomputed from the mission's own steps table (with
p3 = 1 a tick's drive is p1 x its mean load x dt); the same mission without ``[truth]``, bit for
bit, when the truth repeats the scenario's values; tomllib reading what missionsim writes.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from campaign_kit import TINY_SCENARIO, write_campaign

import missionsim
from missionsim.campaign import execute_campaign, load_campaign
from missionsim.cli import main
from missionsim.errors import ConfigError
from missionsim.tomlwrite import dumps

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def scenario(tmp_path, body: str, name: str = "truth.toml"):
    """TINY_SCENARIO (whose last table is [fault]) followed by ``body``."""
    path = tmp_path / name
    path.write_text(TINY_SCENARIO + body)
    return path


def test_truth_keys_are_typed_and_kept_as_dotted_keys(tmp_path):
    path = scenario(tmp_path, '[truth]\n"fault.p1" = 1.5e-4\n"fault.p3" = 3\n'
                              '"fault.process_var" = 0.02\n')
    sc = missionsim.load_scenario(path)
    assert sc.truth.values == (("fault.p1", 1.5e-4), ("fault.p3", 3.0), ("fault.process_var", 0.02))
    assert isinstance(dict(sc.truth.values)["fault.p3"], float)
    assert sc.fault.p1 == 5e-5 and sc.fault.process_var == 0.01  # the planner's are unchanged
    truth = sc.truth_fault()
    assert (truth.p1, truth.p3, truth.process_var, truth.critical) == (1.5e-4, 3.0, 0.02, 1e4)
    # the table form [truth.fault] is the same scenario
    table = scenario(tmp_path, "[truth.fault]\np1 = 1.5e-4\np3 = 3\nprocess_var = 0.02\n", "t.toml")
    assert missionsim.load_scenario(table) == sc


@pytest.mark.parametrize("body,key,words", [
    ('"cost.w_time" = 1.0', "truth.cost.w_time", "is not a parameter of the fault model"),
    ('"fault.model" = "exponential"', "truth.fault.model", "is not a parameter"),
    ('"fault.critical" = 50.0', "truth.fault.critical", "is not a parameter"),
    ('"fault.bounded" = false', "truth.fault.bounded", "is not a parameter"),
    ('"fault.q1" = 1.0', "truth.fault.q1", "is not a parameter"),
    ('"fault.rate" = 1.0', "truth.fault.rate", "is not a parameter"),  # the exponential's key
    ('"fault.p1" = -1.0', "truth.fault.p1", "must be > 0"),
    ('"fault.p2" = 1.5', "truth.fault.p2", "must be < 1"),
    ('"fault.p1" = "big"', "truth.fault.p1", "expected a number"),
    ('"fault.p1" = 1e-4\n[truth.fault]\np1 = 2e-4', "truth.fault.p1", "is given twice"),
    ('"fault.p3" = 400.0', "truth.fault", "is not a finite number"),
])
def test_keys_that_are_not_the_fault_models_are_refused(tmp_path, capsys, body, key, words):
    path = scenario(tmp_path, f"[truth]\n{body}\n")
    with pytest.raises(ConfigError) as err:
        missionsim.load_scenario(path)
    assert err.value.key == key and words in err.value.message
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and key in lines[0]


def test_a_models_own_keys_are_its_truth_keys(tmp_path):
    body = 'model = "exponential"\nrate = 0.05\n[truth]\n"fault.rate" = 0.1\n'  # in [fault]
    sc = missionsim.load_scenario(scenario(tmp_path, body))
    assert dict(sc.truth_fault().params)["rate"] == 0.1 and dict(sc.fault.params)["rate"] == 0.05
    with pytest.raises(ConfigError, match="truth.fault.p1: is not a parameter of the fault model "
                                          "'exponential'"):
        missionsim.load_scenario(scenario(tmp_path, body + '"fault.p1" = 1e-4\n', "e.toml"))


def test_without_a_different_truth_the_mission_is_unchanged(tmp_path):
    """A [truth] that repeats the scenario's values runs the second model instance and the
    truth's own drive of every leg, and gives the same mission bit for bit."""
    plain = missionsim.load_scenario(scenario(tmp_path, ""))
    same = plain.replace(**{"truth.fault.p1": plain.fault.p1, "truth.fault.p3": plain.fault.p3})
    assert same.truth.values and same != plain
    a, b = missionsim.run_mission(plain), missionsim.run_mission(same)
    assert a.steps.equals(b.steps) and a.plans.equals(b.plans)
    assert {k: v for k, v in a.summary.items() if k not in ("wall_time_s", "config")} == \
        {k: v for k, v in b.summary.items() if k not in ("wall_time_s", "config")}


def test_the_truth_grows_by_its_own_p1_and_the_filter_by_the_scenarios(tmp_path):
    """p3 = 1 and no truth noise: the truth is f <- f + p1_true (mean load) dt sqrt(f), which
    the steps table lets us recompute; the estimate follows the measured truth."""
    body = ('p3 = 1.0\np1 = 2e-3\n[truth]\n"fault.p1" = 6e-3\n"fault.process_var" = 0.0\n'
            '"fault.initial_mean" = 1.0\n"fault.initial_var" = 0.0\n')
    sc = missionsim.load_scenario(scenario(tmp_path, body))
    steps = missionsim.run_mission(sc).steps
    f = [1.0]
    for load in steps.load.to_numpy()[1:]:
        f.append(f[-1] + 6e-3 * load * sc.health.dt * math.sqrt(f[-1]))
    np.testing.assert_allclose(steps.fault_true, f, rtol=1e-9)
    assert f[-1] > 5.0  # it grew
    late = slice(len(f) // 2, None)
    assert np.abs(steps.fault_mean[late] - steps.fault_true[late]).max() < 1.0
    # with the scenario's p1 the same loads would grow it about a third as fast
    planned = [1.0]
    for load in steps.load.to_numpy()[1:]:
        planned.append(planned[-1] + 2e-3 * load * sc.health.dt * math.sqrt(planned[-1]))
    assert math.sqrt(f[-1]) - 1 == pytest.approx(3 * (math.sqrt(planned[-1]) - 1), rel=0.02)


def test_summary_json_records_the_truth_and_reruns_the_mission(tmp_path):
    path = scenario(tmp_path, '[truth]\n"fault.p1" = 1.5e-4\n')
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--set", "truth.fault.p3=3.2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["truth"] == {"fault": {"p1": 1.5e-4, "p3": 3.2}}
    again = missionsim.run_mission(missionsim.load_scenario(summary["config"]))
    assert again.summary["fault_eom_true"] == summary["fault_eom_true"]
    # and through the TOML missionsim writes (a campaign's archived scenario.toml)
    archived = tmp_path / "archived.toml"
    archived.write_text(dumps(summary["config"]))
    assert tomllib.loads(archived.read_text())["truth"] == {"fault": {"p1": 1.5e-4, "p3": 3.2}}
    assert missionsim.load_scenario(archived).truth == missionsim.load_scenario(
        summary["config"]).truth


def test_a_scenario_without_truth_records_none():
    assert "truth" not in missionsim.load_scenario({}).to_dict()


def test_a_campaign_sweeps_the_truth_and_its_fingerprint_covers_it(tmp_path, capsys):
    body = '[sweep]\n"truth.fault.p1" = [5e-5, 1.5e-4]\n'
    path = write_campaign(tmp_path, body, replications=2, maps=2)
    camp = load_campaign(path)
    assert [dict(r.overrides)["truth.fault.p1"] for r in camp.runs] == [5e-5] * 2 + [1.5e-4] * 2
    other = load_campaign(write_campaign(tmp_path / "b", body.replace("1.5e-4", "2e-4"),
                                         replications=2, maps=2))
    assert other.fingerprint != camp.fingerprint
    done = execute_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
    assert done.failed == 0
    runs = done.runs
    assert set(runs["truth.fault.p1"]) == {5e-5, 1.5e-4}
    # the truth's p1 changes the truth, not the plan: the faster crack ends larger
    by = runs.groupby("truth.fault.p1").fault_eom_true.mean()
    assert by[1.5e-4] > 4 * by[5e-5]
    # resuming the folder after the truth's values changed is refused: another campaign
    changed = write_campaign(tmp_path, body.replace("1.5e-4", "2e-4"), replications=2, maps=2)
    assert changed == path
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--resume"]) == 2
    assert "another campaign" in capsys.readouterr().err
    # a base scenario with [truth] is another campaign
    base = tmp_path / "b" / "base.toml"
    base.write_text(TINY_SCENARIO + '[truth]\n"fault.p3" = 3.1\n')
    assert load_campaign(tmp_path / "b" / "camp.toml").fingerprint != other.fingerprint
