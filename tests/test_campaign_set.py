"""``missionsim campaign FILE --set`` for the campaign file's own keys (replications, maps,
seed, [report], [sweep], a case's keys) beside the base scenario's, and ``--dry-run``'s estimate
of the wall time.

Oracle: the campaign file written with the same values by hand, loaded without --set; the
estimate's arithmetic with a clock that says how long each mission took."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from campaign_kit import TWO_CASES, write_campaign

from missionsim.campaign.runner import dry_run, time_estimate, timed_specs
from missionsim.campaign.spec import load_campaign, split_settings
from missionsim.cli import main
from missionsim.errors import ConfigError


def _same(a, b) -> None:
    """The two campaigns run the same runs on the same base."""
    assert [r.to_dict() for r in a.runs] == [r.to_dict() for r in b.runs]
    assert a.base == b.base and a.report == b.report and a.name == b.name


def test_settings_split_into_the_campaign_files_and_the_base_scenarios():
    in_file, base = split_settings({"replications": 4, "maps": 2, "seed": 5, "name": "x",
                                    "case[a.b].cost.w_time": 1.0, "case.s2.cost.w_time": 0.5,
                                    "report.baseline": "time", "sweep.fault.p1": [1e-5],
                                    "fault.critical": 50.0, "prognosis.method": "particle",
                                    "map.seed": 3})
    assert list(in_file) == ["replications", "maps", "seed", "name", "case[a.b].cost.w_time",
                             "case.s2.cost.w_time", "report.baseline", "sweep.fault.p1"]
    assert base == {"fault.critical": 50.0, "prognosis.method": "particle", "map.seed": 3}


def test_top_level_keys_are_set_as_if_the_file_said_so(tmp_path):
    path = write_campaign(tmp_path / "a", TWO_CASES, replications=3, maps=3, seed=11)
    by_hand = write_campaign(tmp_path / "b", TWO_CASES, replications=4, maps=2, seed=5)
    got = load_campaign(path, {"replications": 4, "maps": 2, "seed": 5})
    _same(got, load_campaign(by_hand))
    assert got.settings == {"replications": 4, "maps": 2, "seed": 5}
    assert (got.replications, got.maps, got.seed) == (4, 2, 5)


def test_a_cases_keys_in_either_spelling_and_in_either_spelling_of_the_file(tmp_path):
    # case "time" writes "cost.w_time" quoted, case "prognosis" as a dotted path
    path = write_campaign(tmp_path / "a", TWO_CASES, replications=2, maps=None)
    by_hand = TWO_CASES.replace('"cost.w_time" = 1.0', '"cost.w_time" = 0.5\n'
                                '"cost.w_terrain" = 0.5')
    by_hand = by_hand.replace("cost.w_time = 0.0\ncost.w_prognosis = 1.0",
                              "cost.w_time = 0.25\ncost.w_prognosis = 0.75")
    expected = load_campaign(write_campaign(tmp_path / "b", by_hand, replications=2, maps=None))
    got = load_campaign(path, {"case[time].cost.w_time": 0.5, "case.time.cost.w_terrain": 0.5,
                               "case[prognosis].cost.w_prognosis": 0.75,
                               "case.prognosis.cost.w_time": 0.25})
    _same(got, expected)
    assert dict(got.cases[0].overrides) == {"cost.w_time": 0.5, "cost.w_terrain": 0.5}


def test_sweep_and_report_tables_are_set_or_made(tmp_path):
    path = write_campaign(tmp_path / "a", TWO_CASES, replications=2, maps=None)
    by_hand = TWO_CASES + ('[sweep]\n"fault.critical" = [100.0, 200.0]\n'
                           '[report]\nbaseline = "time"\n')
    expected = load_campaign(write_campaign(tmp_path / "b", by_hand, replications=2, maps=None))
    got = load_campaign(path, {"sweep.fault.critical": [100.0, 200.0],
                               "report.baseline": "time"})
    _same(got, expected)
    assert got.run_count == 8 and got.report.baseline == "time"


def test_base_scenario_keys_still_override_the_base(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    got = load_campaign(path, {"fault.critical": 77.0, "replications": 2})
    assert got.base.fault.critical == 77.0 and got.replications == 2


@pytest.mark.parametrize("setting,words", [
    ("case[nope].cost.w_time=1", "--set case[nope].cost.w_time: names no case of"),
    ("case.time=1", "expected case[NAME].KEY=VALUE"),
    ("replications=0", "replications: must be >= 1, got 0 (set by --set replications=0)"),
    ("maps=9", "maps: must be between 1 and replications (1), got 9 (set by --set maps=9)"),
    ("report.baseline=nobody", "report.baseline: names no case: 'nobody'"),
    ("case[time].cost.w_time=0.5", "case[time].cost.w_time: w_time + w_terrain + w_prognosis "
                                   "must sum to 1"),
    ("report.nope=1", "report.nope: unknown key"),
])
def test_a_bad_campaign_setting_is_one_line_naming_it(tmp_path, capsys, setting, words):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    out = tmp_path / "o"
    assert main(["campaign", str(path), "--out", str(out), "--set", setting]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_a_setting_names_the_set_it_came_from_in_the_api(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    with pytest.raises(ConfigError, match=r"set by overrides replications=-2"):
        load_campaign(path, {"replications": -2})


def test_the_campaign_runs_what_was_set_and_records_it(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=3, maps=3)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet",
                 "--set", "replications=1", "--set", "maps=1",
                 "--set", "case[prognosis].cost.w_prognosis=0.5",
                 "--set", "case[prognosis].cost.w_time=0.5"]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 2 and list(runs.case) == ["time", "prognosis"]
    assert runs.loc[runs.case == "prognosis", "cost.w_time"].tolist() == [0.5]
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["replications"] == 1
    assert manifest["set"] == {"replications": 1, "maps": 1,
                               "case[prognosis].cost.w_prognosis": 0.5,
                               "case[prognosis].cost.w_time": 0.5}


def test_the_timed_runs_spread_over_the_run_order(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=5, maps=None)
    campaign = load_campaign(path)
    specs = timed_specs(campaign, 3)
    assert [s.index for s in specs] == [0, 4, 9]  # first, middle, last of 10
    assert {s.case for s in specs} == {"time", "prognosis"}
    assert [s.index for s in timed_specs(campaign, 1)] == [0]


def test_the_estimate_extrapolates_the_median_over_the_workers(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=5, maps=None)  # 10 runs
    campaign = load_campaign(path)
    ticks = iter([0.0, 3.0, 10.0, 11.0, 20.0, 21.2])  # missions of 3, 1 and 1.2 s
    lines = time_estimate(campaign, workers=4, timed=3, clock=lambda: next(ticks))
    # median 1.2 s; start-up 3 - 1.2 = 1.8 s; 10 runs over 4 workers
    expected = 1.8 + 10 * 1.2 / 4
    assert lines[0].startswith(f"estimated wall time: {expected:.3g} s (10 runs x 1.2 s a "
                               "mission, the median of 3 timed here (1-3 s), / 4 workers, + "
                               "1.8 s start-up of a worker)")
    assert len(lines) == 1  # no timed mission failed
    ticks = iter([0.0, 2.0])  # one run, many workers: one worker does it
    one = load_campaign(write_campaign(tmp_path / "one", TWO_CASES.split("[[case]]")[0]
                                       + '[[case]]\nname = "only"\n', replications=1,
                                       maps=None))
    line = time_estimate(one, workers=8, timed=3, clock=lambda: next(ticks))[0]
    assert line.startswith("estimated wall time: 2 s (1 runs x 2 s a mission, the median of 1 "
                           "timed here (2-2 s), / 1 worker, + 0 s start-up")


def test_dry_run_times_missions_and_still_writes_nothing(tmp_path, capsys):
    path = write_campaign(tmp_path, TWO_CASES, replications=2, maps=None)
    out = tmp_path / "out"
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["campaign", str(path), "--out", str(out), "--dry-run", "--workers", "2",
                 "--set", "replications=3"]) == 0
    text = capsys.readouterr().out
    assert "6 runs" in text and "set in the campaign: replications = 3" in text
    assert "estimated wall time: " in text and "/ 2 workers" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == before and not out.exists()
    assert dry_run(path, out, timed=0)[-2].startswith("case prognosis")  # no estimate


def test_a_dry_run_with_nowhere_to_cache_kernels_says_so_instead_of_timing(tmp_path,
                                                                          monkeypatch):
    from missionsim.campaign import runner

    path = write_campaign(tmp_path, TWO_CASES, replications=2, maps=None)
    monkeypatch.setattr(runner, "compiled_cache_problem", lambda: "numba cannot keep them")
    monkeypatch.setattr(runner, "time_estimate", lambda *a, **k: pytest.fail("timed"))
    lines = dry_run(path, tmp_path / "out")
    assert "not timed: numba cannot keep them" in lines
