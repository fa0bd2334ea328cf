"""The streamed report (issue 22): the summary from one pass of aggregates is the in-memory
``summarize`` (means, intervals over the maps, counts, rates), from runs.parquet and from the
shards alike; ``--streamed`` (or a table over the budget) writes the figures and an index that
says so; the aggregates' memory does not grow with the runs."""

from __future__ import annotations

import re
import shutil
import tracemalloc

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from campaign_kit import TWO_CASES, write_campaign
from matplotlib.scale import LogTransform
from matplotlib.transforms import IdentityTransform

from missionsim.campaign.sketch import QuantileSketch
from missionsim.campaign.store import read_manifest, read_runs, runs_batches
from missionsim.campaign.streamed import aggregate, run_keys
from missionsim.campaign.summary import summarize
from missionsim.cli import main
from missionsim.report import streamed as streamed_report
from missionsim.report import streamed_calibration
from missionsim.report.figures import box_stats


def _frames(frame: pd.DataFrame, rows: int):
    for a in range(0, len(frame), rows):
        yield frame.iloc[a:a + rows].reset_index(drop=True)


def _assert_same_summary(streamed: pd.DataFrame, held: pd.DataFrame) -> None:
    assert list(streamed.columns) == list(held.columns)
    pd.testing.assert_frame_equal(streamed, held, check_dtype=False, rtol=1e-9, atol=1e-12)


def _synthetic(seed: int = 0) -> pd.DataFrame:
    """Runs of three cases × two sweep points: maps with unequal runs, one case all on one map,
    failed runs, NaN values among the ok ones, a 0/1 share metric and a count."""
    rng = np.random.default_rng(seed)
    rows = []
    for case, maps in (("b", [3, 1, 5, 2]), ("a", [4]), ("c", [1, 1, 1, 2, 6])):
        for x in (0.5, 2.0):
            for m, reps in enumerate(maps):
                for r in range(reps):
                    failed = rng.random() < 0.1
                    rows.append({
                        "case": case, "replication": r, "seed": int(rng.integers(1 << 30)),
                        "status": "failed" if failed else "ok",
                        "error": "RuntimeError: x" if failed else None, "sweep.x": x,
                        "map.seed": 100 + m if len(maps) > 1 else 7,
                        "outcome": None if failed else ("goal_reached" if rng.random() < 0.7
                                                        else "fault_limit"),
                        "path_length": np.nan if failed or rng.random() < 0.1
                        else rng.normal(20 + m, 2) * x,
                        "fault_eom_true": np.nan if failed else rng.lognormal(0, 2),
                        "covered_last": np.nan if failed else float(rng.random() < 0.8),
                        "replans": np.nan if failed else float(rng.integers(0, 9)),
                        "run": len(rows)})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("batch", [1, 7, 1000])
def test_streamed_summary_is_summarize(batch):
    runs = _synthetic()
    keys = ["case", "sweep.x"]
    held = summarize(runs, keys, ["sweep.x"])
    agg = aggregate(_frames(runs, batch), keys, ["sweep.x"], ["path_length"])
    _assert_same_summary(agg.summary(), held)
    assert set(held.maps) == {1, 4, 5}  # one map, and several with unequal runs
    assert held.covered_last_ci95_high.max() <= 1.0


def test_a_case_without_finite_values_or_a_single_run():
    runs = _synthetic(3)
    runs.loc[runs.case == "a", "path_length"] = np.nan
    one = runs[runs.case == "c"].iloc[:1].assign(case="d", status="ok", path_length=4.0)
    runs = pd.concat([runs, one], ignore_index=True).assign(run=lambda f: range(len(f)))
    held = summarize(runs, ["case"], ["sweep.x"])
    agg = aggregate(_frames(runs, 5), ["case"], ["sweep.x"])
    _assert_same_summary(agg.summary(), held)


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("streamed")
    path = write_campaign(folder, TWO_CASES + '[sweep]\n"estimator.guess" = [0.4, 0.55]\n',
                          replications=4, maps=2)
    out = folder / "out"
    from missionsim.campaign import shards, store

    with pytest.MonkeyPatch.context() as mp:  # shards of 5 runs: three, and a record in runs/
        mp.setattr(shards, "SHARD_RUNS", 5)
        mp.setattr(store, "FLUSH_SECONDS", 1e9)
        assert main(["campaign", str(path), "--out", str(out), "--workers", "1",
                     "--quiet"]) == 0
    assert len(list((out / "shards").glob("*.parquet"))) == 3
    return out


def _streamed_summary(out, rows=3):
    manifest = read_manifest(out)
    keys = manifest["group_keys"]
    agg = aggregate(runs_batches(out, manifest, rows=rows), keys, manifest["override_keys"])
    return agg, summarize(read_runs(out, manifest), keys, manifest["override_keys"])


def test_a_campaigns_streamed_summary_from_the_table_and_from_the_shards(campaign_dir,
                                                                         tmp_path):
    agg, held = _streamed_summary(campaign_dir)
    _assert_same_summary(agg.summary(), held)
    csv = pd.read_csv(campaign_dir / "summary.csv")  # what the campaign wrote
    pd.testing.assert_frame_equal(agg.summary(), csv, check_dtype=False, rtol=1e-9)
    assert set(held.maps) == {2} and set(held.runs) == {4}
    partial = tmp_path / "partial"  # no runs.parquet: the shards and the records of runs/
    shutil.copytree(campaign_dir, partial)
    (partial / "runs.parquet").unlink()
    agg, held = _streamed_summary(partial, rows=5)
    assert agg.rows == 16
    _assert_same_summary(agg.summary(), held)
    shutil.rmtree(partial / "shards")  # the records of runs/ alone (a folder before a shard)
    agg, held = _streamed_summary(partial)
    assert agg.rows == int(held.runs.sum()) == 1  # 16 runs: three shards of 5 and one record
    _assert_same_summary(agg.summary(), held)


def _looks_drawn(png) -> None:
    image = mpimg.imread(png)
    assert image.shape[0] > 300 and image.shape[1] > 400
    assert image[..., :3].std() > 0.05


def test_report_streamed_writes_the_figures_and_says_so(campaign_dir, tmp_path, capsys):
    out = tmp_path / "copy"
    shutil.copytree(campaign_dir, out)
    assert main(["report", str(out), "--streamed"]) == 0
    names = {"campaign.png", "fault_eom_true.png", "terrain_cost.png", "path_length.png",
             "mission_time.png", "success_rate.png", "sweep_fault_eom_true.png",
             "sweep_success_rate.png", "sweep_accomplished.png", "calibration.png"}
    made = {p.name for p in (out / "figures").glob("*.png")}
    assert names <= made
    for png in (out / "figures").glob("*.png"):
        _looks_drawn(png)
    html = (out / "index.html").read_text()
    assert "Drawn from streamed aggregates as asked (--streamed)" in html
    assert "Left out of this streamed report" not in html  # no baseline, optimum, steps
    shown = re.findall(r"<img src='([^']+)'", html)
    assert sorted(shown) == sorted(f"figures/{n}" for n in made)
    assert "true fault at end [fault units]" in html  # the compact summary
    assert "index.html" in capsys.readouterr().out


def test_over_the_budget_the_report_streams_by_itself(campaign_dir, tmp_path, monkeypatch):
    out = tmp_path / "copy"
    shutil.copytree(campaign_dir, out)
    estimate = streamed_report.table_bytes(out, read_manifest(out))
    assert 0 < estimate < 1e7  # 16 runs
    monkeypatch.setattr(streamed_report, "BUDGET_BYTES", estimate - 1)
    assert main(["report", str(out)]) == 0
    html = (out / "index.html").read_text()
    assert "Drawn from streamed aggregates since the runs table would take" in html
    monkeypatch.setattr(streamed_report, "BUDGET_BYTES", estimate + 1)
    assert not streamed_report.should_stream(out, read_manifest(out))  # held, as before


@pytest.mark.parametrize("log", [False, True])
def test_sketched_boxes_are_the_values_boxes_within_the_rank_error(log):
    x = np.random.default_rng(1).lognormal(1.0, 1.5, 50_000)
    sketch = QuantileSketch(seed=2)
    sketch.update(x)
    transform = LogTransform(10) if log else IdentityTransform()
    got = streamed_report.sketch_box(sketch, float(x.mean()), transform)
    want = box_stats([x], transform)[0]
    eps = sketch.epsilon()
    for key, q in (("q1", 0.25), ("med", 0.5), ("q3", 0.75)):
        lo, hi = np.quantile(x, [q - eps - 1 / x.size, q + eps + 1 / x.size])
        assert lo <= got[key] <= hi and lo <= want[key] <= hi, key
    for key in ("whislo", "whishi"):  # the whisker ends move with the quartiles' error only
        rank = np.searchsorted(np.sort(x), [got[key], want[key]])
        assert abs(rank[0] - rank[1]) <= 4 * eps * x.size + 2, key


def _synthetic_batches(n: int, rows: int = 1 << 16):
    rng = np.random.default_rng(5)
    cases, status = pd.Series(["a", "b", "c", "d"]), pd.Series(["ok", "failed"])
    for a in range(0, n, rows):
        m = min(rows, n - a)
        yield pd.DataFrame({
            "case": cases.take(rng.integers(0, 4, m)).reset_index(drop=True),
            "status": status.take((rng.random(m) < 0.01).astype(int)).reset_index(drop=True),
            "map.seed": rng.integers(0, 50, m),
            "outcome": pd.Series(["goal_reached"]).take(np.zeros(m, int)).reset_index(drop=True),
            "fault_eom_true": rng.normal(10, 2, m), "path_length": rng.pareto(1.5, m),
            "replans": rng.integers(0, 9, m).astype(float), "run": np.arange(a, a + m)})


def _peak(n: int) -> tuple[int, int]:
    tracemalloc.start()
    agg = aggregate(_synthetic_batches(n), ["case"], (), ["fault_eom_true", "path_length"])
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert agg.rows == n
    return peak, agg.nbytes()


def test_memory_does_not_grow_with_the_runs():
    small, small_held = _peak(100_000)
    large, large_held = _peak(1_000_000)
    table = 1_000_000 * 7 * 8  # what holding the large table's columns alone would take
    assert large < 1.3 * small + 2e6, (small, large)
    assert large < table / 5
    assert large_held < 1.5 * small_held + 1e6  # sketches grow with log(runs), samples not


def test_the_sample_does_not_depend_on_the_batches():
    runs = pd.concat(list(_synthetic_batches(30_000)), ignore_index=True)
    a = aggregate(_frames(runs, 1000), ["case"], (), ["path_length"])
    b = aggregate(_frames(runs, 30_000), ["case"], (), ["path_length"])
    for sa, sb in zip(a.samples, b.samples):
        assert np.array_equal(np.sort(sa["run"]), np.sort(sb["run"]))
        assert sa["run"].size == 2000
    # a bottom-k sample by a hash of the run: the kept runs are those with the smallest keys
    first = a.first_rows[0]["case"]
    ok = runs[(runs.case == first) & (runs.status == "ok")].run.to_numpy()
    assert np.array_equal(np.sort(a.samples[0]["run"]),
                          np.sort(ok[np.argsort(run_keys(ok))[:2000]]))


def test_the_streamed_calibration_is_the_held_one_while_the_sketches_are_exact(campaign_dir):
    """Below a sketch's capacity nothing is compacted: the reliability curves and histograms
    drawn from the sketches are those of the values, line for line."""
    from missionsim.report.calibration import draw_campaign_calibration

    manifest = read_manifest(campaign_dir)
    keys = manifest["group_keys"]
    agg = aggregate(runs_batches(campaign_dir, manifest, rows=5), keys,
                    manifest["override_keys"], streamed_report.sketched_metrics(manifest))
    assert streamed_calibration.has_calibration(agg)
    assert all(s.rank_error == 0 for s in agg.sketches.values())
    names = streamed_report._names(agg, keys)
    got = streamed_calibration.draw_calibration(agg, agg.summary(), names, "t", 0.95)
    want = draw_campaign_calibration(read_runs(campaign_dir, manifest), keys, "t", 0.95)
    for a, b in zip(got.axes[:3], want.axes[:3]):  # the reliability panels
        lines_a = [(ln.get_label(), ln.get_ydata()) for ln in a.get_lines()]
        lines_b = [(ln.get_label(), ln.get_ydata()) for ln in b.get_lines()]
        assert len(lines_a) == len(lines_b) > 2
        for (la, ya), (lb, yb) in zip(lines_a, lines_b):
            assert la == lb
            assert np.allclose(np.asarray(ya, float), np.asarray(yb, float))
    for a, b in zip(got.axes[3:6], want.axes[3:6]):  # the histograms: the same bin heights
        heights_b = [np.round(p.get_path().vertices[:, 1], 9) for p in b.patches]
        heights_a = [np.round(p.get_path().vertices[:, 1], 9) for p in a.patches]
        assert len(heights_a) == len(heights_b) > 0
        for ha, hb in zip(heights_a, heights_b):
            assert set(ha) == set(hb)


def test_the_streamed_rul_figure_is_the_held_one_on_a_small_table():
    """Missions at end of life on several maps: the α-λ bars with their intervals and the
    medians of the RUL coverage and horizon are the held figure's (sample and sketches hold
    every run here)."""
    from missionsim.report.calibration import draw_rul_calibration

    rng = np.random.default_rng(2)
    n = 60
    eol = rng.random(n) < 0.6
    runs = pd.DataFrame({
        "case": np.where(np.arange(n) % 2, "a", "b"), "replication": np.arange(n),
        "seed": np.arange(n), "status": "ok", "error": None, "map.seed": np.arange(n) % 5,
        "outcome": np.where(eol, "end_of_life", "goal_reached"),
        "rul_alpha_lambda": np.where(eol, (rng.random(n) < 0.7).astype(float), np.nan),
        "rul_coverage": np.where(eol, rng.random(n), np.nan),
        "rul_horizon": np.where(eol, rng.uniform(0, 300, n), np.nan), "run": np.arange(n)})
    agg = aggregate(_frames(runs, 7), ["case"], (), streamed_report.sketched_metrics({}))
    names = streamed_report._names(agg, ["case"])
    assert streamed_calibration.eol_missions(agg) == int(eol.sum())
    got = streamed_calibration.draw_rul(agg, agg.summary(), names, "t", "note")
    want = draw_rul_calibration(runs, ["case"], "t")
    bars = [[(p.get_height(), p.get_x()) for p in ax.patches] for ax in (got.axes[0],
                                                                         want.axes[0])]
    assert np.allclose(bars[0], bars[1]) and len(bars[0]) == 2
    ya = [np.asarray(ln.get_ydata(), float) for ln in got.axes[0].get_lines()]
    yb = [np.asarray(ln.get_ydata(), float) for ln in want.axes[0].get_lines()]
    assert len(ya) == len(yb) > 0 and all(np.allclose(u, v) for u, v in zip(ya, yb))
    for ax, column in zip(got.axes[1:], ("rul_coverage", "rul_horizon")):
        medians = [float(ln.get_ydata()[0]) for ln in ax.get_lines()]
        # the sketch's median is the lower middle value (inverted CDF), not numpy's midpoint
        want_medians = [np.quantile(runs.loc[(runs.case == c) & eol, column], 0.5,
                                    method="inverted_cdf") for c in ("b", "a")]
        assert np.allclose(medians, want_medians)
