"""Campaign runs: the same rows for 1 worker, 2 workers and Dask, equal to missions run one by
one; a run that raises, or whose worker dies, fails that run only."""

from __future__ import annotations

import json
import math
import os

import pandas as pd
import pytest
from campaign_kit import (
    TWO_CASES,
    assert_same_rows,
    documented_map_seed,
    documented_noise_seed,
    write_campaign,
)

import missionsim
from missionsim import plugins
from missionsim.campaign import load_campaign
from missionsim.campaign.executors import ProcessPool
from missionsim.campaign.worker import Job
from missionsim.cli import main

BODY = TWO_CASES + ('[sweep]\n"estimator.guess" = [0.4, 0.55]\n'
                    '[sample]\n"fault.initial_var" = { dist = "uniform", loc = 0.005, '
                    'scale = 0.01 }\n')
SUMMARY_SCALARS = ["name", "outcome", "path_length", "mission_time", "travel_steps",
                   "terrain_cost", "fault_eom_mean", "fault_eom_var", "fault_eom_true",
                   "replans", "infeasible_replans", "wall_time_s"]


@pytest.fixture
def test_plugins(monkeypatch):
    """The raise_in_run / exit_in_run cost functions, in this process and in every worker."""
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_test_plugins")
    plugins.reset()
    try:
        yield
    finally:
        plugins.reset()


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory):
    return write_campaign(tmp_path_factory.mktemp("camp"), BODY, replications=3, maps=3, seed=21)


@pytest.fixture(scope="module")
def two_workers(campaign_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("two") / "out"
    return missionsim.run_campaign(campaign_file, workers=2, out=out, progress="quiet")


def test_runs_table_columns_and_one_row_per_run(two_workers, campaign_file):
    runs = two_workers
    assert list(runs.columns[:5]) == ["case", "replication", "seed", "status", "error"]
    overrides = ["cost.w_time", "cost.w_prognosis", "estimator.guess", "fault.initial_var",
                 "map.seed"]
    assert list(runs.columns[5:10]) == overrides
    assert set(SUMMARY_SCALARS) <= set(runs.columns[10:])
    assert "config" not in runs.columns
    assert len(runs) == 2 * 2 * 3 and (runs.status == "ok").all() and runs.error.isna().all()
    # every scalar of a mission's summary.json is a column (the seed is the seed column)
    from missionsim.campaign.worker import scalars
    sc = missionsim.load_scenario(campaign_file.parent / "base.toml")
    summary = scalars(missionsim.run_mission(sc).summary)
    assert set(summary) - {"seed"} <= set(runs.columns)


def test_rows_equal_missions_run_one_by_one(two_workers, campaign_file):
    base = missionsim.load_scenario(campaign_file.parent / "base.toml")
    weights = {"time": {"cost.w_time": 1.0},
               "prognosis": {"cost.w_time": 0.0, "cost.w_prognosis": 1.0}}
    for _, row in two_workers.iterrows():
        r = int(row["replication"])
        assert row["seed"] == documented_noise_seed(21, r)
        assert row["map.seed"] == documented_map_seed(21, r % 3)
        sc = base.replace(**weights[row["case"]], **{
            "estimator.guess": row["estimator.guess"], "map.seed": row["map.seed"],
            "fault.initial_var": row["fault.initial_var"]})
        summary = missionsim.run_mission(sc, seed=row["seed"]).summary
        for key in SUMMARY_SCALARS:
            if key != "wall_time_s":
                assert row[key] == summary[key], key


def test_one_worker_gives_the_same_rows(two_workers, campaign_file, tmp_path):
    one = missionsim.run_campaign(campaign_file, workers=1, out=tmp_path / "one",
                                  progress="quiet")
    assert_same_rows(one, two_workers)


def test_dask_local_cluster_gives_the_same_rows(two_workers, campaign_file, tmp_path):
    if not os.environ.get("CI"):
        pytest.importorskip("distributed")
    runs = missionsim.run_campaign(campaign_file, workers=2, out=tmp_path / "dask",
                                   executor="dask", progress="quiet")
    assert_same_rows(runs, two_workers)


def _failing_campaign(folder):
    body = ('[[case]]\nname = "ok"\n"cost.w_time" = 1.0\n'
            '[[case]]\nname = "raises"\n"cost.method" = "raise_in_run"\n'
            '[[case]]\nname = "dies"\n"cost.method" = "exit_in_run"\n'
            '[[case]]\nname = "also-ok"\n"cost.w_time" = 0.0\n"cost.w_terrain" = 1.0\n')
    return write_campaign(folder, body, replications=3, maps=3, seed=5)


def test_a_raising_run_and_a_dying_worker_fail_only_their_runs(test_plugins, tmp_path, capsys):
    path = _failing_campaign(tmp_path)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "2", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "6 of 12 runs failed" in err
    runs = pd.read_parquet(out / "runs.parquet")
    assert list(runs.case) == ["ok"] * 3 + ["raises"] * 3 + ["dies"] * 3 + ["also-ok"] * 3
    failed = runs[runs.status == "failed"]
    assert set(failed.case) == {"raises", "dies"} and len(failed) == 6
    for e in failed[failed.case == "raises"].error:
        assert e.startswith("RuntimeError: boom from the raise_in_run test plugin")
    for e in failed[failed.case == "dies"].error:
        assert e.startswith("WorkerDied:") and "exit code 17" in e
    assert failed.path_length.isna().all() and failed.outcome.isna().all()
    ok = runs[runs.status == "ok"]
    assert ok.error.isna().all() and (ok.outcome == "goal_reached").all()
    # the runs that did not fail are exactly those of a campaign without the failing cases
    clean = write_campaign(tmp_path / "clean", '[[case]]\nname = "ok"\n"cost.w_time" = 1.0\n'
                           '[[case]]\nname = "also-ok"\n"cost.w_time" = 0.0\n'
                           '"cost.w_terrain" = 1.0\n', replications=3, maps=3, seed=5)
    expected = missionsim.run_campaign(clean, workers=2, out=tmp_path / "clean-out",
                                       progress="quiet")
    got = ok.drop(columns=["cost.method", "run"]).reset_index(drop=True)
    assert_same_rows(got, expected.drop(columns=["run"]), check_dtype=False)  # NaN: int -> float
    record = json.loads((out / "runs" / f"{int(failed.run.iloc[-1]):06d}.json").read_text())
    assert record["status"] == "failed" and record["case"] == "dies"


def test_a_dead_worker_fails_the_run_it_was_on_and_requeues_the_rest(test_plugins, tmp_path):
    camp = load_campaign(_failing_campaign(tmp_path))
    by_case = {c: [s for s in camp.runs if s.case == c] for c in ("ok", "dies", "also-ok")}
    # chunks of three with the dying run in the middle: [ok, dies, also-ok] x 3
    specs = [s for trio in zip(by_case["ok"], by_case["dies"], by_case["also-ok"]) for s in trio]
    pool = ProcessPool(2, Job.here(camp.base), chunk=3)
    records = list(pool.run(specs))
    assert sorted(r.index for r in records) == sorted(s.index for s in specs)  # each once
    status = {r.index: r.status for r in records}
    assert {i for i, st in status.items() if st == "failed"} == {s.index for s in by_case["dies"]}
    for r in records:
        if r.status == "ok":
            assert math.isfinite(r.summary["fault_eom_true"])
    assert not pool._slots  # every worker stopped


def test_the_raising_plugin_fails_in_process_too(test_plugins):
    """The oracle for the error text: the same exception when run directly."""
    sc = missionsim.load_scenario({"name": "p", "cost": {"method": "raise_in_run"}})
    with pytest.raises(RuntimeError, match="boom from the raise_in_run"):
        missionsim.run_mission(sc)


def test_a_worker_validates_a_scenario_once_per_run_overrides_and_gets_the_same(tmp_path):
    """run_scenario sets the seeds of runs that differ only there on the scenario validated
    for the first: every one equals build_scenario's, ``source`` included."""
    from missionsim.campaign.expansion import build_scenario
    from missionsim.campaign.worker import run_scenario

    camp = load_campaign(write_campaign(tmp_path, TWO_CASES, replications=4, maps=3, seed=8))
    for spec in [*camp.runs, *camp.runs]:  # the second pass from the memo only
        got, want = run_scenario(camp.base, spec), build_scenario(camp.base, spec)
        assert got == want and got.source == want.source
        assert (got.seed, got.map.seed) == (spec.seed, spec.overrides["map.seed"])
