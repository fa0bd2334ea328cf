"""The calibration figures of `missionsim report`: the reliability curves are the empirical
CDFs of the runs' PITs, the band is the binomial one, the coverage marker is the share covered,
and every axis has a unit."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import missionsim
from missionsim.report.calibration import (
    LEVELS,
    binomial_band,
    draw_campaign_calibration,
    draw_mission_calibration,
    has_calibration,
    mission_has_calibration,
)

PAPER = "scenarios/paper/s4_weighted.toml"


def _runs(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    n = 40
    frame = pd.DataFrame({"case": ["a"] * n + ["b"] * n, "status": "ok",
                          "pit_first": np.r_[rng.random(n), rng.random(n) ** 3],
                          "pit_mid": np.r_[rng.random(n), rng.random(n)],
                          "pit_last": np.r_[rng.random(n), np.full(n, np.nan)]})
    for w in ("first", "mid", "last"):
        frame[f"covered_{w}"] = (frame[f"pit_{w}"] <= 0.95).astype(float).where(
            frame[f"pit_{w}"].notna())
    frame.loc[3, "pit_first"] = np.nan  # one mission without a PIT
    return frame


def _units(fig) -> None:
    for ax in fig.axes:
        if ax.get_visible() and ax.has_data():
            assert "[" in ax.get_xlabel() or ax.get_xlabel() in ("", "case"), ax.get_title()
            assert "[" in ax.get_ylabel(), ax.get_title()


def test_the_reliability_curves_are_the_empirical_cdfs_of_the_pits():
    runs = _runs()
    fig = draw_campaign_calibration(runs, ["case"], "t", risk=0.95)
    _units(fig)
    first = fig.axes[0]
    curve = next(line for line in first.get_lines() if line.get_label().startswith("b "))
    pits = runs.loc[runs.case == "b", "pit_first"].to_numpy()
    want = [np.mean(pits <= a) for a in LEVELS]  # by a plain loop over the levels
    np.testing.assert_allclose(curve.get_ydata(), want)
    a = next(line for line in first.get_lines() if line.get_label().startswith("a "))
    assert a.get_label() == "a (39 missions)"  # the NaN PIT is left out
    # the case without PITs at the last replan draws no curve there
    assert not any(line.get_label().startswith("b ") for line in fig.axes[2].get_lines())


def test_the_band_is_the_binomial_central_95_percent_range():
    lo, hi = binomial_band(40)
    for level, low, high in zip(LEVELS[::20], lo[::20], hi[::20]):
        counts = np.arange(41)
        cdf = stats.binom.cdf(counts, 40, level)
        assert low == counts[np.argmax(cdf >= 0.025)] / 40
        assert high == counts[np.argmax(cdf >= 0.975)] / 40
    assert lo[0] == hi[0] == 0.0 and lo[-1] == hi[-1] == 1.0


def test_no_figure_without_pits():
    runs = _runs()
    assert has_calibration(runs)
    assert not has_calibration(runs.drop(columns="pit_mid"))  # an older campaign
    assert not has_calibration(runs.assign(pit_first=np.nan, pit_mid=np.nan, pit_last=np.nan))
    plans = pd.DataFrame({"t": [0.0, 4.0], "plan_fvar": [10.0, 9.0]})
    assert not mission_has_calibration(plans)  # a mission folder from before the columns
    assert not mission_has_calibration(plans.assign(pit=np.nan, covered=np.nan,
                                                    rul_true=np.nan))
    assert mission_has_calibration(plans.assign(pit=np.nan, covered=[0.0, np.nan]))


@pytest.mark.parametrize("overrides", [{"estimator.guess": 0.35}, {"fault.critical": 120.0}])
def test_the_mission_figure_draws_the_pits_and_the_rul_cone(overrides):
    r = missionsim.run_mission(missionsim.load_scenario(PAPER).replace(**overrides), seed=1)
    assert mission_has_calibration(r.plans)
    fig = draw_mission_calibration(r.summary, r.plans)
    _units(fig)
    top = fig.axes[0]
    shown = np.concatenate([line.get_ydata() for line in top.get_lines()
                            if line.get_label().startswith("PIT")])
    np.testing.assert_array_equal(np.sort(shown), np.sort(r.plans.pit.dropna().to_numpy()))
    if r.summary["outcome"] == "end_of_life":
        assert len(fig.axes) == 2
        cone = fig.axes[1]
        truth = next(line for line in cone.get_lines() if line.get_label().startswith("true"))
        np.testing.assert_allclose(truth.get_ydata(), r.plans.rul_true)
        assert cone.get_ylabel() == "RUL [s]"
    else:
        assert len(fig.axes) == 2 and fig.axes[1].get_yscale() == "log"
    assert not math.isnan(r.plans.pit.iloc[0]) or r.summary["outcome"] != "goal_reached"
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_the_rul_figure_shows_the_share_meeting_alpha_lambda():
    from missionsim.report.calibration import draw_rul_calibration, has_rul_calibration

    runs = pd.DataFrame({"case": ["a"] * 4 + ["b"] * 3, "status": "ok",
                         "rul_alpha_lambda": [1.0, 0.0, 1.0, np.nan, 0.0, 0.0, 1.0],
                         "rul_coverage": [1.0, 0.9, 0.8, np.nan, 1.0, 0.5, 0.75],
                         "rul_horizon": [40.0, np.nan, 12.0, np.nan, 3.0, 8.0, 20.0]})
    assert has_rul_calibration(runs) and not has_rul_calibration(runs.assign(rul_coverage=np.nan))
    fig = draw_rul_calibration(runs, ["case"], "t")
    _units(fig)
    bars = [patch.get_height() for patch in fig.axes[0].patches]
    assert bars == pytest.approx([2 / 3, 1 / 3])  # NaN (no t_lambda) is not counted
    medians = [line.get_ydata()[0] for line in fig.axes[2].get_lines()]
    assert medians == [26.0, 8.0]
    import matplotlib.pyplot as plt

    plt.close(fig)
