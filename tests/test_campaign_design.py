"""Campaign designs ([design]): the points as cases, SALib's indices from the runs, the
simplex and its non-dominated set, and designs through the workers and a kill and resume."""

from __future__ import annotations

import itertools
import signal
import sys
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO, assert_same_rows, write_campaign
from missionsim_design_plugins import ishigami

from missionsim import plugins
from missionsim.campaign import execute_campaign, load_campaign
from missionsim.cli import main
from missionsim.report import make_report
from missionsim.report.design import dominates, pareto_front, sensitivity_table, simplex_table

ISHIGAMI_S1 = {"estimator.x1": 0.3139, "estimator.x2": 0.4424, "estimator.x3": 0.0}
ISHIGAMI_ST = {"estimator.x1": 0.5576, "estimator.x2": 0.4424, "estimator.x3": 0.2437}

ISHIGAMI_BODY = """\
[[case]]
name = "f"
"estimator.method" = "ishigami"
[design]
method = "sobol"
N = {n}
[design.keys]
"estimator.x1" = [-3.141592653589793, 3.141592653589793]
"estimator.x2" = [-3.141592653589793, 3.141592653589793]
"estimator.x3" = [-3.141592653589793, 3.141592653589793]
[report]
metrics = ["ishigami"]
"""


@pytest.fixture
def design_plugins(monkeypatch):
    """The Ishigami estimator and observer, in this process and in every worker."""
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_design_plugins")
    plugins.reset()
    try:
        yield
    finally:
        plugins.reset()


def manifest_of(campaign) -> dict:
    """What the report reads of a campaign (as campaign.json holds it)."""
    return {"design": campaign.design_manifest(), "report": campaign.report.to_dict(),
            "cases": [{"name": c.name, "overrides": c.overrides} for c in campaign.cases],
            "maps": campaign.maps}


def runs_of(campaign, metric: str, f) -> pd.DataFrame:
    """A runs table whose ``metric`` is ``f`` of each run's overrides (no mission run); one run
    per case for a campaign loaded without its runs."""
    specs = campaign.runs or [SimpleNamespace(case=c.name, replication=0, overrides=c.overrides)
                              for c in campaign.cases]
    rows = [{"case": s.case, "replication": s.replication, "status": "ok",
             "outcome": "goal_reached", **s.overrides, metric: f(s.overrides)} for s in specs]
    return pd.DataFrame(rows)


def _ishigami_of(o: dict) -> float:
    return ishigami(o["estimator.x1"], o["estimator.x2"], o["estimator.x3"])


def _within(table: pd.DataFrame, index: str, expected: dict, slack: float = 0.0) -> None:
    rows = table[table["index"] == index].set_index("key")
    for key, value in expected.items():
        got, conf = rows.loc[key, "value"], rows.loc[key, "conf"]
        assert abs(got - value) <= conf + slack, (index, key, got, conf, value)


# ---- the Ishigami function ---------------------------------------------------------------------

def test_ishigami_indices_from_the_design_points_match_the_analytic_ones(design_plugins,
                                                                        tmp_path):
    """N = 1024 (5120 points): SALib's indices of the Ishigami function at missionsim's design
    points, with missionsim's per-point means, hold the analytic values in their bootstrap
    intervals, and the intervals are narrow."""
    path = write_campaign(tmp_path, ISHIGAMI_BODY.format(n=1024), replications=1, maps=None)
    campaign = load_campaign(path, expand_runs=False)
    assert len(campaign.cases) == 1024 * 5
    runs = runs_of(campaign, "ishigami", _ishigami_of)
    table, notes = sensitivity_table(runs, {"f": [c.name for c in campaign.cases]},
                                     campaign.design_manifest(), ["ishigami"], seed=1)
    assert not notes
    _within(table, "S1", ISHIGAMI_S1)
    _within(table, "ST", ISHIGAMI_ST)
    assert (table.conf < 0.1).all()


def test_ishigami_as_missions_through_the_campaign_and_report(design_plugins, tmp_path,
                                                             figures_laid_out_not_rendered):
    """N = 64 (320 missions, 2 workers): every run is a real mission whose observer computes
    the Ishigami function of its scenario; sensitivity.csv holds SALib's indices of exactly
    those values, and the analytic indices lie in their bootstrap intervals."""
    path = write_campaign(tmp_path, ISHIGAMI_BODY.format(n=64), replications=1, maps=None,
                          scenario=TINY_SCENARIO)
    done = execute_campaign(path, workers=2, out=tmp_path / "out", progress="quiet")
    assert done.failed == 0 and len(done.runs) == 320
    expected = [_ishigami_of(s.overrides) for s in done.campaign.runs]
    assert np.allclose(done.runs.ishigami.to_numpy(), expected, rtol=0, atol=1e-12)
    make_report(done.out)
    table = pd.read_csv(done.out / "sensitivity.csv")
    direct, _ = sensitivity_table(runs_of(done.campaign, "ishigami", _ishigami_of),
                                  {"f": [c.name for c in done.campaign.cases]},
                                  done.campaign.design_manifest(), ["ishigami"], seed=11)
    pd.testing.assert_frame_equal(table, direct, check_exact=False, rtol=1e-9)
    _within(table, "S1", ISHIGAMI_S1)
    _within(table, "ST", ISHIGAMI_ST)
    assert (done.out / "figures" / "sensitivity_ishigami.png").is_file()


def test_second_order_indices_of_ishigami(design_plugins, tmp_path):
    """Ishigami's only interaction is x1 x x3: S13 = ST1 - S1 ≈ 0.2437, S12 = S23 = 0."""
    body = ISHIGAMI_BODY.format(n=512).replace("N = 512", "N = 512\nsecond_order = true")
    campaign = load_campaign(write_campaign(tmp_path, body, replications=1, maps=None),
                             expand_runs=False)
    assert len(campaign.cases) == 512 * 8
    table, _ = sensitivity_table(runs_of(campaign, "ishigami", _ishigami_of),
                                 {"f": [c.name for c in campaign.cases]},
                                 campaign.design_manifest(), ["ishigami"], seed=3)
    x1, x2, x3 = ISHIGAMI_S1
    _within(table, "S2", {f"{x1} x {x2}": 0.0, f"{x1} x {x3}": 0.2437, f"{x2} x {x3}": 0.0})


# ---- Morris and the Latin hypercube ------------------------------------------------------------

MORRIS = """[design]
method = "morris"
trajectories = 12
levels = 4
[design.keys]
"fault.p3" = [2.0, 4.0]
"estimator.guess" = [0.3, 0.7]
"vehicle.sensor_range" = { bounds = [2, 5], integer = true }
"""


def test_morris_effects_of_a_linear_function_are_its_slopes(tmp_path):
    """y = 3 p3 + 0 guess + r: each elementary effect over the key's range is the slope times
    the range (here 6 and 0), so μ* = 6 and 0 with σ = 0 (the integer key's effect depends on
    where the step lands: it is positive, its σ is not 0)."""
    campaign = load_campaign(write_campaign(tmp_path, MORRIS, replications=1, maps=None),
                             expand_runs=False)
    assert len(campaign.cases) == 12 * 4
    runs = runs_of(campaign, "y", lambda o: 3 * o["fault.p3"] + o["vehicle.sensor_range"])
    table, _ = sensitivity_table(runs, {"base": [c.name for c in campaign.cases]},
                                 campaign.design_manifest(), ["y"], seed=0)
    got = table.set_index(["index", "key"]).value
    assert got["mu_star", "fault.p3"] == pytest.approx(6.0)
    assert got["sigma", "fault.p3"] == pytest.approx(0.0, abs=1e-9)
    assert got["mu_star", "estimator.guess"] == pytest.approx(0.0, abs=1e-12)
    assert got["mu_star", "vehicle.sensor_range"] > 0
    ranges = {c.overrides["vehicle.sensor_range"] for c in campaign.cases}
    assert ranges <= {2, 3, 4, 5} and all(isinstance(v, int) for v in ranges)


def test_morris_through_missions_and_the_report(tmp_path, figures_laid_out_not_rendered):
    """The report's Morris effects of real missions are SALib's of the same per-point means at
    the points the manifest kept (the unit cube through campaign.json and back)."""
    path = write_campaign(tmp_path, MORRIS.replace("trajectories = 12", "trajectories = 2")
                          + '[report]\nmetrics = ["fault_eom_true"]\n', replications=1, maps=None)
    done = execute_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
    make_report(done.out)
    table = pd.read_csv(done.out / "sensitivity.csv")
    direct, _ = sensitivity_table(done.runs, {"base": [c.name for c in done.campaign.cases]},
                                  done.campaign.design_manifest(), ["fault_eom_true"], seed=11)
    pd.testing.assert_frame_equal(table, direct, check_exact=False, rtol=1e-9)
    assert set(table["index"]) == {"mu", "mu_star", "sigma"} and len(table) == 9
    assert (done.out / "figures" / "sensitivity_fault_eom_true.png").is_file()


def test_latin_hypercube_is_stratified_seeded_and_scaled(tmp_path):
    body = """[design]
method = "lhs"
samples = 20
[design.keys]
"fault.p1" = { bounds = [1e-5, 1e-3], log = true }
"estimator.guess" = { dist = "norm", loc = 0.55, scale = 0.05 }
"vehicle.sensor_range" = { bounds = [1, 20], integer = true }
"""
    path = write_campaign(tmp_path, body, replications=2, maps=2)
    campaign = load_campaign(path)
    assert len(campaign.cases) == 20 and len(campaign.runs) == 40
    p1 = np.array([c.overrides["fault.p1"] for c in campaign.cases])
    u = (np.log(p1) - np.log(1e-5)) / (np.log(1e-3) - np.log(1e-5))
    assert sorted(np.floor(u * 20).astype(int)) == list(range(20))  # one point per stratum
    from scipy.stats import norm
    g = norm.cdf([c.overrides["estimator.guess"] for c in campaign.cases], 0.55, 0.05)
    assert sorted(np.floor(g * 20).astype(int)) == list(range(20))
    ranges = sorted(c.overrides["vehicle.sensor_range"] for c in campaign.cases)
    assert ranges == list(range(1, 21))  # 20 strata of 20 integers: each once
    again = load_campaign(path)
    assert [c.overrides for c in again.cases] == [c.overrides for c in campaign.cases]
    # common random numbers: replication r has the same map and noise at every point
    for r in (0, 1):
        seeds = {(s.seed, s.overrides["map.seed"]) for s in campaign.runs if s.replication == r}
        assert len(seeds) == 1


# ---- the simplex --------------------------------------------------------------------------------

SIMPLEX = '[design]\nmethod = "simplex"\nstep = {step}\n'


@pytest.mark.parametrize("step,count", [(0.1, 66), (0.25, 15), (0.05, 231)])
def test_simplex_points_are_the_grid_summing_to_one(tmp_path, step, count):
    campaign = load_campaign(write_campaign(tmp_path, SIMPLEX.format(step=step),
                                            replications=1, maps=None))
    keys = ["cost.w_time", "cost.w_terrain", "cost.w_prognosis"]
    points = [tuple(c.overrides[k] for k in keys) for c in campaign.cases]
    assert len(points) == count == len(set(points))
    assert all(abs(sum(p) - 1) <= 1e-12 for p in points)
    n = round(1 / step)  # brute force: every triple of multiples of the step summing to 1
    grid = {(i, j, n - i - j) for i, j in itertools.product(range(n + 1), repeat=2)
            if i + j <= n}
    assert {tuple(round(w * n) for w in p) for p in points} == grid
    assert all(abs(w * n - round(w * n)) < 1e-9 for p in points for w in p)


def test_dry_run_lists_every_point(tmp_path, capsys):
    path = write_campaign(tmp_path, SIMPLEX.format(step=0.25), replications=2, maps=2)
    assert main(["campaign", str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "15 cases (1 x 15 simplex design points)" in out
    assert out.count("case d0") == 15
    assert "case d014: cost.w_time = 1.0, cost.w_terrain = 0.0, cost.w_prognosis = 0.0" in out


def _synthetic_runs(means: dict[str, tuple[float, float]], reps: int, idio: float,
                    seed: int = 0) -> pd.DataFrame:
    """Two outputs per point: its true means, a map effect shared by every point on the map
    (large) and a small noise of its own; replication r on map r % 10."""
    rng = np.random.default_rng(seed)
    shared = rng.normal(0, 5.0, size=(reps, 2))
    rows = []
    for name, (a, b) in means.items():
        own = rng.normal(0, idio, size=(reps, 2))
        for r in range(reps):
            rows.append({"case": name, "replication": r, "status": "ok",
                         "outcome": "goal_reached", "map.seed": r % 10,
                         "a": a + shared[r, 0] + own[r, 0], "b": b + shared[r, 1] + own[r, 1]})
    return pd.DataFrame(rows)


def brute_front(means: dict[str, tuple[float, float]]) -> set[str]:
    return {p for p, (a, b) in means.items()
            if not any(x <= a and y <= b and (x, y) != (a, b) for x, y in means.values())}


def test_front_of_a_synthetic_metric_is_the_known_one():
    """Well-separated points under a large map effect: the paired differences find the
    front that the true means have (brute force), where the per-point intervals overlap."""
    means = {"p0": (1, 9), "p1": (2, 5), "p2": (4, 3), "p3": (8, 1), "p4": (3, 6),
             "p5": (5, 5), "p6": (9, 9), "p7": (4.5, 3.5)}
    runs = _synthetic_runs(means, reps=40, idio=0.3)
    dominated = pareto_front(runs, list(means), ["a", "b"], maps=10)
    assert {p for p, by in dominated.items() if not by} == brute_front(means)         == {"p0", "p1", "p2", "p3"}
    assert set(dominated["p4"]) == {"p1"} and set(dominated["p7"]) == {"p2"}
    # the means alone would not tell p1 from p5 with confidence: their intervals overlap
    table = simplex_table(runs.assign(w1=0.0, w2=0.0), {"c": list(means)}, ["w1", "w2"],
                          ["a", "b"], maps=10).set_index("point")
    assert table.loc["p5", "a_ci95_low"] < table.loc["p1", "a_ci95_high"]
    assert table.front.to_dict() == {p: p in brute_front(means) for p in means}


def test_a_difference_within_the_noise_dominates_nothing():
    """p1 is better than p0 on means by less than the paired noise: both stay on the front;
    on the other hand a point worse on average in one output never dominates."""
    means = {"p0": (2.0, 3.0), "p1": (1.98, 2.98)}
    runs = _synthetic_runs(means, reps=20, idio=1.0, seed=2)
    assert all(not by for by in pareto_front(runs, list(means), ["a", "b"], 10).values())
    assert not dominates([("a", -1.0, -1.5, -0.5), ("b", 0.01, -0.2, 0.22)])
    assert dominates([("a", -1.0, -1.5, -0.5), ("b", 0.0, -0.2, 0.2)])
    assert not dominates([("a", -0.1, -0.2, 0.1), ("b", -0.1, -0.3, 0.05)])
    # more success is better: a positive difference of the success rate is an improvement
    assert dominates([("success_rate", 0.2, 0.1, 0.3), ("b", -0.1, -0.3, 0.05)])


def test_simplex_report_writes_pareto_csv_and_ternary_figures(tmp_path,
                                                              figures_laid_out_not_rendered):
    path = write_campaign(tmp_path, SIMPLEX.format(step=0.5), replications=2, maps=2)
    done = execute_campaign(path, workers=1, out=tmp_path / "out", progress="quiet")
    report = make_report(done.out)
    table = pd.read_csv(done.out / "pareto.csv")
    assert len(table) == 6 and table.front.any()
    assert {"mission_time_mean", "fault_eom_true_ci95_low", "success_rate",
            "dominated_by"} <= set(table.columns)
    names = {p.name for p in report.figures}
    assert {"simplex_mission_time.png", "simplex_fault_eom_true.png", "pareto.png"} <= names
    assert "pareto.csv" in (done.out / "index.html").read_text()


# ---- workers, kill and resume --------------------------------------------------------------------

def test_one_and_two_workers_give_the_same_rows(tmp_path):
    path = write_campaign(tmp_path, SIMPLEX.format(step=0.5), replications=2, maps=2)
    one = execute_campaign(path, workers=1, out=tmp_path / "one", progress="quiet")
    two = execute_campaign(path, workers=2, out=tmp_path / "two", progress="quiet")
    assert len(one.runs) == 12
    assert_same_rows(one.runs, two.runs)


def test_a_killed_design_campaign_resumes_to_the_same_rows(tmp_path):
    from test_campaign_resume import _run_files, _start, _wait_for_runs

    path = write_campaign(tmp_path, SIMPLEX.format(step=0.1), replications=1, maps=None)
    reference = execute_campaign(path, workers=2, out=tmp_path / "reference", progress="quiet")
    out = tmp_path / "out"
    proc = _start(path, out, "--quiet")
    _wait_for_runs(out, 8, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    assert 8 <= len(_run_files(out)) < 66, "the campaign finished before it was killed"
    done = execute_campaign(path, workers=2, out=out, resume=True, progress="quiet")
    assert 0 < done.ran < 66
    assert_same_rows(done.runs, reference.runs)


# ---- bad input -----------------------------------------------------------------------------------

@pytest.mark.parametrize("table,key,words", [
    ('method = "sobel"\nN = 8\n[design.keys]\n"fault.p3" = [2, 4]\n"fault.p1" = [1e-5, 1e-4]',
     "design.method", "did you mean 'sobol'"),
    ('method = "sobol"\nN = 12\n[design.keys]\n"fault.p3" = [2, 4]\n"fault.p1" = [1, 2]',
     "design.N", "power of 2"),
    ('method = "sobol"\n[design.keys]\n"fault.p3" = [2, 4]\n"fault.p1" = [1, 2]',
     "design.N", "missing"),
    ('method = "lhs"\nsamples = 4\n[design.keys]\n"fault.p3" = [4, 2]',
     "design.keys.fault.p3", "below the high"),
    ('method = "lhs"\nsamples = 4\n[design.keys]\n"fault.p1" = { bounds = [0, 1], log = true }',
     "design.keys.fault.p1.bounds", "> 0"),
    ('method = "lhs"\nsamples = 4\n[design.keys]\n"vehicle.sensor_range" = '
     '{ bounds = [1.5, 4], integer = true }', "design.keys.vehicle.sensor_range.bounds",
     "integer bounds"),
    ('method = "lhs"\nsamples = 4\n[design.keys]\n"fault.p9" = [1, 2]',
     "design.keys.fault.p9", "unknown key"),
    ('method = "lhs"\nsamples = 4\n[design.keys]\n"fault.p3" = { dist = "nrm" }',
     "design.keys.fault.p3.dist", "unknown distribution"),
    ('method = "morris"\ntrajectories = 4\nlevels = 5\n[design.keys]\n"fault.p3" = [2, 4]',
     "design.levels", "even"),
    ('method = "simplex"\nstep = 0.3', "design.step", "divide 1"),
    ('method = "simplex"\nstep = 0.5\nkeys = ["cost.w_time"]', "design.keys", "at least two"),
    ('method = "simplex"\nstep = 0.5\nN = 4', "design.N", "unknown key"),
    ('method = "lhs"\nsamples = 4\n[design.keys]\n"seed" = [1, 2]', "design.keys.seed",
     "not design inputs"),
])
def test_bad_design_is_one_line_naming_file_and_key(tmp_path, capsys, table, key, words):
    path = write_campaign(tmp_path, f"[design]\n{table}\n", replications=1, maps=None)
    assert main(["campaign", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(path) in err and key in err and words in err, err


def test_a_design_key_set_elsewhere_or_a_sweep_is_refused(tmp_path, capsys):
    body = '[[case]]\nname = "a"\n"cost.w_time" = 1.0\n' + SIMPLEX.format(step=0.5)
    path = write_campaign(tmp_path, body, replications=1, maps=None)
    assert main(["campaign", str(path), "--dry-run"]) == 2
    assert "design.keys: cost.w_time is also set by case 'a'" in capsys.readouterr().err
    body = '[sweep]\n"fault.p3" = [2.0, 3.0]\n' + SIMPLEX.format(step=0.5)
    path = write_campaign(tmp_path, body, replications=1, maps=None)
    assert main(["campaign", str(path), "--dry-run"]) == 2
    assert "sweep: a campaign with [design] takes no [sweep]" in capsys.readouterr().err
    body = SIMPLEX.format(step=0.5) + '[report]\nmetrics = ["mission_time"]\n'
    path = write_campaign(tmp_path, body, replications=1, maps=None)
    assert main(["campaign", str(path), "--dry-run"]) == 2
    assert "report.metrics: a simplex design trades off two outputs" in capsys.readouterr().err


def test_without_salib_a_sobol_design_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "SALib", None)  # import SALib raises ImportError
    body = '[design]\nmethod = "sobol"\nN = 4\n[design.keys]\n"fault.p3" = [2, 4]\n' \
           '"fault.p1" = [1e-5, 1e-4]\n'
    path = write_campaign(tmp_path, body, replications=1, maps=None)
    assert main(["campaign", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'missionsim[design]'" in err
    # the simplex and the Latin hypercube need no SALib
    path = write_campaign(tmp_path, SIMPLEX.format(step=0.5), replications=1, maps=None)
    assert main(["campaign", str(path), "--dry-run"]) == 0
