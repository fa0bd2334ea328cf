"""Per-case statistics against independent formulas, the summary CSV, the terminal table, and
the progress display."""

from __future__ import annotations

import io
import math
import statistics

import numpy as np
import pandas as pd
import pytest
from campaign_kit import TWO_CASES, write_campaign
from rich.console import Console
from scipy import stats

from missionsim import reference
from missionsim.campaign import execute_campaign
from missionsim.campaign.intervals import mean_ci, wilson
from missionsim.campaign.progress import CampaignProgress
from missionsim.campaign.summary import summarize, summary_table


@pytest.mark.parametrize("n", [2, 5, 40])
def test_mean_ci_is_the_t_interval(n):
    x = np.random.default_rng(n).normal(3.0, 2.0, n)
    count, mean, sd, low, high = mean_ci(np.r_[x, np.nan])  # NaN (a failed run) is left out
    assert count == n
    assert mean == pytest.approx(statistics.fmean(x))
    assert sd == pytest.approx(statistics.stdev(x))
    lo, hi = stats.t.interval(0.95, n - 1, loc=statistics.fmean(x), scale=stats.sem(x))
    assert (low, high) == (pytest.approx(lo), pytest.approx(hi))
    assert math.isnan(mean_ci(np.array([1.0]))[3]) and mean_ci(np.array([]))[0] == 0


@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (37, 200)])
def test_wilson_interval_inverts_the_score_test(k, n):
    """The Wilson interval is every p that the score test |p̂ - p| <= z sqrt(p(1-p)/n) keeps."""
    p = np.linspace(0, 1, 2_000_001)
    kept = p[np.abs(k / n - p) <= stats.norm.ppf(0.975) * np.sqrt(p * (1 - p) / n)]
    low, high = wilson(k, n)
    assert low == pytest.approx(kept.min(), abs=1e-6)
    assert high == pytest.approx(kept.max(), abs=1e-6)


def test_summarize_groups_rates_and_statistics():
    rng = np.random.default_rng(0)
    rows = []
    for case, n in (("b", 12), ("a", 8)):  # run order, not alphabetical
        for r in range(n):
            status = "failed" if (case == "b" and r < 2) else "ok"
            outcome = None if status == "failed" else ("end_of_life" if r == 5 else "goal_reached")
            rows.append({"case": case, "replication": r, "seed": r, "status": status,
                         "error": None, "cost.w_time": 1.0, "outcome": outcome,
                         "path_length": np.nan if status == "failed" else rng.normal(20, 1),
                         "run": len(rows)})
    runs = pd.DataFrame(rows)
    summary = summarize(runs, ["case"], ["cost.w_time"])
    assert list(summary.case) == ["b", "a"]
    b = summary.iloc[0]
    assert (b.runs, b.ok, b.failed, b.goal_reached) == (12, 10, 2, 9)
    assert b.success_rate == pytest.approx(9 / 12) and b.failure_rate == pytest.approx(2 / 12)
    assert (b.success_ci95_low, b.success_ci95_high) == wilson(9, 12)
    ok_b = runs[(runs.case == "b") & (runs.status == "ok")].path_length
    assert b.path_length_mean == pytest.approx(ok_b.mean())
    assert b.path_length_std == pytest.approx(ok_b.std(ddof=1))
    assert "cost.w_time_mean" not in summary and "replication_mean" not in summary
    text = _render(summary_table(summary, ["case"], "t"))
    lo, hi = wilson(9, 12)
    assert "b" in text and f"75% [{100 * lo:.0f}, {100 * hi:.0f}]" in text and "±" in text


def test_a_share_column_gets_a_proportions_interval_within_0_and_1():
    """covered_* flags are 0/1 per mission: their interval is Wilson's (never above 1, never a
    point with no misses), where a t interval would pass 1."""
    runs = pd.DataFrame({"case": "c", "replication": range(20), "seed": range(20),
                         "status": "ok", "error": None, "outcome": "goal_reached",
                         "covered_last": [1.0] * 19 + [0.0], "replans": [3.0] * 19 + [4.0],
                         "run": range(20)})
    row = summarize(runs, ["case"]).iloc[0]
    assert (row.covered_last_ci95_low, row.covered_last_ci95_high) == wilson(19, 20)
    assert row.covered_last_ci95_high < 1.0
    t = mean_ci(runs.replans.to_numpy())  # a count keeps its t interval
    assert (row.replans_ci95_low, row.replans_ci95_high) == (t.low, t.high)
    assert mean_ci(runs.covered_last.to_numpy()).high > 1.0  # what the t interval would say


def _render(table) -> str:
    console = Console(file=io.StringIO(), width=200)
    console.print(table)
    return console.file.getvalue()


def test_summary_csv_matches_the_runs_table(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES + '[sweep]\n"estimator.guess" = [0.4, 0.55]\n',
                          replications=3, maps=3)
    done = execute_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
    csv = pd.read_csv(tmp_path / "out" / "summary.csv")
    again = summarize(pd.read_parquet(tmp_path / "out" / "runs.parquet"),
                      ["case", "estimator.guess"], done.campaign.override_keys)
    pd.testing.assert_frame_equal(csv, again, check_dtype=False)
    assert len(csv) == 4 and set(csv.runs) == {3}
    for m in ("path_length", "mission_time", "fault_eom_true", "travel_steps"):
        assert {f"{m}_mean", f"{m}_std", f"{m}_ci95_low", f"{m}_ci95_high"} <= set(csv.columns)
    first = done.runs[(done.runs.case == "time") & (done.runs["estimator.guess"] == 0.4)]
    assert csv.path_length_mean[0] == pytest.approx(first.path_length.mean())
    # three replications on three maps: one run per map, so the per-run t interval
    lo, hi = stats.t.interval(0.95, 2, loc=first.path_length.mean(),
                              scale=stats.sem(first.path_length))
    assert set(csv.maps) == {3}
    assert (csv.path_length_ci95_low[0], csv.path_length_ci95_high[0]) == pytest.approx((lo, hi))
    # every column is on the reference page (docs/reference.md, summary.csv)
    documented = reference.COLUMNS["summary.csv"]
    patterns = [c.replace("<metric>", "") for c in documented if c.startswith("<metric>")]
    for column in csv.columns:
        assert column in documented or column == "estimator.guess" or any(
            column.endswith(p) for p in patterns), column
    assert list(csv.columns[:4]) == ["case", "estimator.guess", "runs", "maps"]


def test_plain_progress_lines_and_quiet():
    buf = io.StringIO()
    with CampaignProgress("camp", 40, done=10, mode="plain", stream=buf) as bar:
        for i in range(30):
            bar.advance(failed=i in (3, 4))
    lines = buf.getvalue().splitlines()
    assert 1 <= len(lines) <= 8  # about one line per tenth, not one per run
    assert lines[-1].startswith("camp: 40/40 runs (100%)") and "2 failed" in lines[-1]
    assert "runs/s" in lines[-1] and "ETA" in lines[-1]
    quiet = io.StringIO()
    with CampaignProgress("camp", 5, mode="quiet", stream=quiet) as bar:
        for _ in range(5):
            bar.advance()
    assert quiet.getvalue() == ""
    assert CampaignProgress("camp", 5, stream=io.StringIO()).mode == "plain"  # not a terminal


def test_rich_progress_bar():
    buf = io.StringIO()
    with CampaignProgress("camp", 4, mode="rich", stream=buf) as bar:
        for _ in range(4):
            bar.advance(failed=True)
    text = buf.getvalue()
    assert "4/4" in text and "4 failed" in text and "runs/s" in text
