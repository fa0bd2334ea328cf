"""`missionsim report` for `[report]` campaigns: paired differences against a baseline case,
metrics against the swept key, and the full-knowledge damage optimum.

Oracles: statistics computed by hand here (per-map means, Student's t, Wilson at an effective
size written out), networkx shortest paths for the optimum."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pandas as pd
import pytest
from campaign_kit import write_campaign
from scipy import stats
from test_report import _index_images, _looks_drawn

import missionsim
from missionsim.cli import main
from missionsim.report.oracle import damage_optimum
from missionsim.report.paired import paired_differences
from missionsim.world.grid import grid_for


def _runs(values: dict[str, list[float]], maps: int | None = None) -> pd.DataFrame:
    rows = []
    for case, xs in values.items():
        for r, x in enumerate(xs):
            rows.append({"case": case, "replication": r, "status": "ok", "damage": x})
    return pd.DataFrame(rows)


def test_paired_differences_without_maps_by_hand():
    base = [10.0, 12.0, 9.0, 11.0, 10.0]
    other = [8.0, 12.0, 10.0, 7.0, 9.0]
    t = paired_differences(_runs({"b": base, "a": other}), "b", ["damage"])
    row = t.iloc[0]
    d = np.array(other) - np.array(base)  # -2, 0, 1, -4, -1
    half = stats.t.ppf(0.975, 4) * d.std(ddof=1) / math.sqrt(5)
    assert row.case == "a" and row.pairs == 5 and row.units == 5
    assert row.mean_diff == pytest.approx(d.mean())
    assert (row.diff_ci95_low, row.diff_ci95_high) == pytest.approx((d.mean() - half,
                                                                     d.mean() + half))
    assert row.win_rate == pytest.approx(3 / 5) and row.tie_rate == pytest.approx(1 / 5)
    z = stats.norm.ppf(0.975)  # Wilson, written out
    p, n = 3 / 5, 5
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    w = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert (row.win_ci95_low, row.win_ci95_high) == pytest.approx((centre - w, centre + w))
    assert row.median_ratio == pytest.approx(np.median(np.array(base) / np.array(other)))


def test_paired_differences_cluster_by_map():
    """Eight replications on four maps (r mod 4): the unit is the map."""
    base = np.random.default_rng(0).uniform(5, 15, 8)
    other = base + np.array([-1.0, 0.5, -2.0, -0.5, 1.0, -1.0, 0.3, -0.2])  # 5 wins of 8
    t = paired_differences(_runs({"b": list(base), "a": list(other)}), "b", ["damage"], maps=4)
    row = t.iloc[0]
    d = other - base
    per_map = np.array([d[[m, m + 4]].mean() for m in range(4)])
    half = stats.t.ppf(0.975, 3) * per_map.std(ddof=1) / 2.0
    assert row.units == 4 and row.pairs == 8
    assert row.mean_diff == pytest.approx(per_map.mean())
    assert row.diff_ci95_high - row.diff_ci95_low == pytest.approx(2 * half)
    # the win rate: Wilson at Korn and Graubard's effective size over the four maps, by hand
    win = (d < 0).astype(float)
    p = win.mean()
    e = np.array([(win[[m, m + 4]] - p).sum() for m in range(4)])
    assert p == 5 / 8
    deff = max(1.0, (4 / 3) * (e @ e) / 64 / (p * (1 - p) / 7))
    n_eff = 8 / deff * (stats.t.ppf(0.975, 7) / stats.t.ppf(0.975, 3)) ** 2
    z = stats.norm.ppf(0.975)
    centre = (p + z * z / (2 * n_eff)) / (1 + z * z / n_eff)
    w = z * math.sqrt(p * (1 - p) / n_eff + z * z / (4 * n_eff ** 2)) / (1 + z * z / n_eff)
    assert (row.win_ci95_low, row.win_ci95_high) == pytest.approx(
        (max(0.0, centre - w), min(1.0, centre + w)))


def test_paired_differences_per_sweep_point():
    runs = pd.concat([_runs({"b": [1.0, 2.0], "a": [0.5, 1.0]}).assign(x=1),
                      _runs({"b": [1.0, 2.0], "a": [3.0, 4.0]}).assign(x=2)])
    t = paired_differences(runs, "b", ["damage"], ["x"])
    assert list(t.x) == [1, 2]
    assert list(t.mean_diff) == pytest.approx([-0.75, 2.0])
    assert list(t.win_rate) == [1.0, 0.0]


@pytest.mark.parametrize("seed", [0, 3])
def test_damage_optimum_is_the_networkx_shortest_path(seed):
    sc = missionsim.load_scenario({"map": {"width": 12, "height": 9, "seed": seed},
                                   "vehicle": {"start": [1, 1], "goal": [11, 8]}})
    grid = grid_for(sc)
    t, h, w = grid.terrain, 9, 12

    def per_length(te):
        f = sc.fault
        return min(f.p1 * (50 * (v * te ** 0.2 + te * v ** 0.5)) ** f.p3 / v
                   for v in sc.vehicle.speeds)

    g = nx.Graph()
    for x in range(w + 1):
        for y in range(h + 1):
            if x < w:
                te = min(t[j, x] for j in (y - 1, y) if 0 <= j < h)
                if te < 1.0:
                    g.add_edge((x, y), (x + 1, y), d=per_length(te))
            if y < h:
                te = min(t[y, i] for i in (x - 1, x) if 0 <= i < w)
                if te < 1.0:
                    g.add_edge((x, y), (x, y + 1), d=per_length(te))
            if x < w and y < h and t[y, x] < 1.0:
                for a, b in (((x, y), (x + 1, y + 1)), ((x + 1, y), (x, y + 1))):
                    g.add_edge(a, b, d=math.sqrt(2) * per_length(t[y, x]))
    want = nx.dijkstra_path_length(g, (1, 1), (11, 8), weight="d")
    assert damage_optimum(sc) == pytest.approx(want, rel=1e-12)


STUDY = """\
[[case]]
name = "terrain"
"cost.w_time" = 0.0
"cost.w_terrain" = 1.0
[[case]]
name = "prognosis"
"cost.w_time" = 0.0
"cost.w_prognosis" = 1.0
[sweep]
"vehicle.sensor_range" = [2, 9]
[report]
baseline = "terrain"
metrics = ["damage", "fault_eom_true"]
optimum = true
"""


def test_a_report_campaign_draws_its_comparisons(tmp_path):
    path = write_campaign(tmp_path, STUDY, replications=4, maps=2)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
    names = {p.name for p in (out / "figures").glob("*.png")}
    assert {"paired_damage.png", "paired_fault_eom_true.png", "sweep_damage.png",
            "sweep_success_rate.png", "sweep_accomplished.png", "sweep_damage_ratio.png",
            "damage_optimum.png"} <= names
    for name in names:
        _looks_drawn(out / "figures" / name)
    assert sorted(_index_images(out / "index.html")) == sorted(f"figures/{n}" for n in names)
    table = pd.read_csv(out / "paired.csv")
    runs = pd.read_parquet(out / "runs.parquet")
    assert set(table.case) == {"prognosis"} and set(table["vehicle.sensor_range"]) == {2, 9}
    # the table's numbers are the runs' own paired differences
    for _, row in table.iterrows():
        at = runs[runs["vehicle.sensor_range"] == row["vehicle.sensor_range"]]
        a = at[at.case == "prognosis"].set_index("replication")[row.metric]
        b = at[at.case == "terrain"].set_index("replication")[row.metric]
        per_map = (a - b).groupby(a.index % 2).mean()
        assert row.mean_diff == pytest.approx(per_map.mean())
        assert row.pairs == 4 and row.units == 2
