"""Campaign files: expansion into runs, seeds from the run's identity alone, [sample] draws, and
one clear line with exit 2 for bad input before any run starts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from campaign_kit import TINY_SCENARIO, documented_map_seed, documented_noise_seed, write_campaign
from scipy import stats

from missionsim.campaign import load_campaign
from missionsim.cli import main
from missionsim.errors import ConfigError

CASES3 = """\
[[case]]
name = "a"
"cost.w_time" = 1.0
[[case]]
name = "b"
"cost.w_time" = 0.0
"cost.w_terrain" = 1.0
[[case]]
name = "c"
cost = { w_time = 0.0, w_prognosis = 1.0 }
"""


def test_cases_sweep_and_replications_expand_in_order(tmp_path):
    body = CASES3 + '[sweep]\n"estimator.guess" = [0.4, 0.55]\n"vehicle.sensor_range" = [2, 3, 4]\n'
    camp = load_campaign(write_campaign(tmp_path, body, replications=2, maps=None))
    points = list(itertools.product([0.4, 0.55], [2, 3, 4]))
    assert len(camp.runs) == 3 * len(points) * 2
    expected = [(c, p, r) for c in "abc" for p in range(len(points)) for r in range(2)]
    assert [(s.case, s.point, s.replication) for s in camp.runs] == expected
    assert [s.index for s in camp.runs] == list(range(len(camp.runs)))
    for s in camp.runs:
        guess, reach = points[s.point]
        assert s.overrides["estimator.guess"] == guess
        assert s.overrides["vehicle.sensor_range"] == reach
    c_run = next(s for s in camp.runs if s.case == "c")
    assert c_run.overrides["cost.w_prognosis"] == 1.0  # inline and nested tables give dotted keys
    assert camp.override_keys == ["cost.w_time", "cost.w_terrain", "cost.w_prognosis",
                                  "estimator.guess", "vehicle.sensor_range"]
    assert camp.group_keys == ["case", "estimator.guess", "vehicle.sensor_range"]


def test_seeds_follow_the_documented_rule(tmp_path):
    camp = load_campaign(write_campaign(tmp_path, CASES3, replications=6, maps=4, seed=77))
    for s in camp.runs:
        assert s.seed == documented_noise_seed(77, s.replication)
        assert s.overrides["map.seed"] == documented_map_seed(77, s.replication % 4)
    by_rep = {}
    for s in camp.runs:  # common random numbers: every case of a replication shares map and noise
        by_rep.setdefault(s.replication, set()).add((s.seed, s.overrides["map.seed"]))
    assert all(len(v) == 1 for v in by_rep.values())
    assert len({s.seed for s in camp.runs}) == 6
    assert len({s.overrides["map.seed"] for s in camp.runs}) == 4


def _identity_seeds(camp):
    return {(s.case, s.replication): (s.seed, s.overrides.get("fault.initial_mean"))
            for s in camp.runs}


def test_seeds_depend_on_identity_not_on_order(tmp_path):
    sample = '[sample]\n"fault.initial_mean" = { dist = "norm", loc = 0.0, scale = 0.1 }\n'
    top = "common_random_numbers = false\n"
    a = load_campaign(write_campaign(tmp_path / "a", top + CASES3 + sample, replications=4))
    tables = ["[[case]]" + t for t in CASES3.split("[[case]]")[1:]]
    new = '[[case]]\nname = "new"\n"cost.w_time" = 1.0\n'
    body = top + new + "".join(reversed(tables)) + sample  # a new case first, the rest reversed
    b = load_campaign(write_campaign(tmp_path / "b", body, replications=4))
    assert [s.case for s in b.runs[::4]] == ["new", "c", "b", "a"]
    sa, sb = _identity_seeds(a), _identity_seeds(b)
    assert all(sb[k] == v for k, v in sa.items())
    # without common random numbers the cases get different seeds and draws
    assert len({sa[(c, 0)] for c in "abc"}) == 3


def test_sampled_values_follow_their_distribution(tmp_path):
    body = ('[sample]\n"fault.initial_mean" = { dist = "norm", loc = 0.5, scale = 0.2 }\n'
            '"map.seed" = { dist = "randint", low = 0, high = 1000 }\n')
    camp = load_campaign(write_campaign(tmp_path, body, replications=400, maps=None))
    means = np.array([s.overrides["fault.initial_mean"] for s in camp.runs])
    assert stats.kstest(means, stats.norm(0.5, 0.2).cdf).pvalue > 1e-3
    seeds = [s.overrides["map.seed"] for s in camp.runs]
    assert all(isinstance(v, int) and 0 <= v < 1000 for v in seeds)
    assert stats.chisquare(np.bincount(np.array(seeds) // 100, minlength=10)).pvalue > 1e-3
    # another sampled key does not change this one's draws
    more = body + '"estimator.guess" = { dist = "uniform", loc = 0.3, scale = 0.4 }\n'
    again = load_campaign(write_campaign(tmp_path / "more", more, replications=400, maps=None))
    assert [s.overrides["fault.initial_mean"] for s in again.runs] == list(means)


def test_explicit_seed_wins_and_is_not_an_override_column(tmp_path):
    camp = load_campaign(write_campaign(tmp_path, '[sweep]\nseed = [5, 6]\n', replications=1,
                                        maps=None))
    assert [s.seed for s in camp.runs] == [5, 6]
    assert "seed" not in camp.override_keys


BAD = {
    "unknown dotted key": ('[[case]]\nname = "x"\n"cost.w_tme" = 1.0\n', "case[x].cost.w_tme"),
    "sweep over a missing key": ('[sweep]\n"vehicle.sped" = [0.2, 0.4]\n', "sweep.vehicle.sped"),
    "unknown section": ('[sweep]\n"costs.w_time" = [1.0]\n', "sweep.costs.w_time"),
    "empty sweep list": ('[sweep]\n"estimator.guess" = []\n', "sweep.estimator.guess"),
    "empty sweep table": ("[sweep]\n", "sweep"),
    "sweep not a list": ('[sweep]\n"estimator.guess" = 0.5\n', "sweep.estimator.guess"),
    "unknown distribution": ('[sample]\n"fault.p1" = { dist = "nrom", loc = 1e-5 }\n',
                             "sample.fault.p1.dist"),
    "bad distribution parameter": ('[sample]\n"fault.p1" = { dist = "norm", scale = -1.0 }\n',
                                   "sample.fault.p1"),
    "sampled value out of range": ('[sample]\n"prognosis.risk" = { dist = "uniform", loc = 2 }\n',
                                   "sample.prognosis.risk"),
    "bad value in a case": ('[[case]]\nname = "x"\n"prognosis.risk" = 1.5\n',
                            "case[x].prognosis.risk"),
    "weights of a case": ('[[case]]\nname = "half"\n"cost.w_time" = 0.5\n', "case[half].cost.w_time"),
    "unknown component": ('[[case]]\nname = "x"\n"cost.method" = "nope"\n', "case[x].cost.method"),
    "case not an array": ('[case]\nname = "x"\n', "case"),
    "duplicate case": ('[[case]]\nname = "x"\n[[case]]\nname = "x"\n', "case[x].name"),
    "key in case and sweep": ('[[case]]\nname = "x"\n"estimator.guess" = 0.5\n'
                              '[sweep]\n"estimator.guess" = [0.4]\n', "sweep.estimator.guess"),
    "map.seed with maps": ('[sweep]\n"map.seed" = [1, 2]\n', "sweep.map.seed"),
    "unknown top-level key": ("replicatons = 3\n", "replicatons"),
    "bad seed in a sweep": ('[sweep]\nseed = [1, -1]\n', "sweep.seed"),
    "seed of the wrong type": ('[sweep]\nseed = [1, "a"]\n', "sweep.seed"),
    "bad seed in a case": ('[[case]]\nname = "x"\nseed = 1\n[[case]]\nname = "y"\nseed = -1\n',
                           "case[y].seed"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_campaign_is_a_config_error_naming_file_and_key(tmp_path, case):
    body, key = BAD[case]
    path = write_campaign(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.file == str(path)
    assert err.value.key == key, str(err.value)
    assert str(path) in str(err.value) and key in str(err.value)


def test_missing_or_absent_base_scenario(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\nreplications = 2\n')
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert (err.value.file, err.value.key) == (str(path), "scenario")
    path.write_text('name = "c"\nscenario = "nowhere.toml"\n')
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert (err.value.file, err.value.key) == (str(path), "scenario")
    assert "nowhere.toml" in str(err.value)


def test_an_invalid_base_scenario_names_its_own_file(tmp_path):
    path = write_campaign(tmp_path, "", scenario=TINY_SCENARIO + "[limits]\nmax_step = 3\n")
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.file == str(tmp_path / "base.toml") and err.value.key == "limits.max_step"


@pytest.mark.parametrize("case", ["unknown dotted key", "empty sweep list", "unknown distribution",
                                  "sweep over a missing key"])
def test_cli_exit_2_with_one_line_before_any_run(tmp_path, capsys, case):
    body, key = BAD[case]
    path = write_campaign(tmp_path, body)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and key in err and "Traceback" not in err
    assert not out.exists()  # nothing started


def test_cli_missing_base_scenario_exit_2(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\n')
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "scenario" in err


def test_cli_bad_options_exit_2_before_any_run(tmp_path, capsys):
    path = write_campaign(tmp_path, "")
    out = tmp_path / "out"
    for argv in (["--workers", "0"], ["--scheduler", "tcp://127.0.0.1:1"],
                 ["--resume", "--force"]):
        assert main(["campaign", str(path), "--out", str(out), *argv]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err
        assert not out.exists()


# ---- linked sweeps and the [report] table -------------------------------------------------------

LINKED = CASES3 + """\
[sweep]
"fault.p2" = [0.25, 0.5]
"fault.p3" = [2.0, 3.0, 4.0]
"fault.p1" = { with = "fault.p3", values = [1e-3, 5e-5, 2e-6] }
"""


def test_a_linked_key_moves_with_its_axis(tmp_path):
    camp = load_campaign(write_campaign(tmp_path, LINKED, replications=2, maps=None))
    assert camp.axes == ["fault.p2", "fault.p3"] and camp.linked == {"fault.p1": "fault.p3"}
    assert len(camp.runs) == 3 * 2 * 3 * 2  # the linked key adds no points
    p1_of = {2.0: 1e-3, 3.0: 5e-5, 4.0: 2e-6}
    points = set()
    for s in camp.runs:
        o = s.overrides
        assert o["fault.p1"] == p1_of[o["fault.p3"]]
        points.add((s.point, o["fault.p2"], o["fault.p3"]))
    assert sorted(points) == [(p, a, b) for p, (a, b) in
                              enumerate(itertools.product([0.25, 0.5], [2.0, 3.0, 4.0]))]
    assert camp.group_keys == ["case", "fault.p2", "fault.p3"]
    assert "fault.p1" in camp.override_keys


@pytest.mark.parametrize("sweep,key", [
    ('"fault.p3" = [2.0, 3.0]\n"fault.p1" = { with = "fault.p3", values = [1e-3] }\n',
     "sweep.fault.p1.values"),
    ('"fault.p1" = { with = "fault.p3", values = [1e-3] }\n', "sweep.fault.p1.with"),
    ('"fault.p3" = [2.0]\n"fault.p1" = { with = "fault.p3", value = [1e-3] }\n',
     "sweep.fault.p1.value"),
    ('"fault.p3" = [2.0]\n"fault.p1" = { with = 3, values = [1e-3] }\n', "sweep.fault.p1.with"),
])
def test_bad_linked_sweeps_name_the_key(tmp_path, sweep, key):
    path = write_campaign(tmp_path, CASES3 + "[sweep]\n" + sweep, replications=1, maps=None)
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.key == key


def test_the_report_table(tmp_path):
    body = LINKED + '[report]\nbaseline = "b"\nmetrics = ["damage"]\nx = "fault.p3"\noptimum = true\n'
    camp = load_campaign(write_campaign(tmp_path, body, replications=1, maps=None))
    assert camp.report.baseline == "b" and camp.report.metrics == ("damage",)
    assert camp.report.x == "fault.p3" and camp.report.optimum is True
    assert load_campaign(write_campaign(tmp_path, LINKED, replications=1, maps=None)
                         ).report.baseline is None


@pytest.mark.parametrize("table,key", [
    ('baseline = "z"', "report.baseline"), ('metrics = "damage"', "report.metrics"),
    ('x = "fault.p1"', "report.x"), ('optimum = 1', "report.optimum"), ('colour = 1', "report.colour"),
])
def test_bad_report_tables_name_the_key(tmp_path, table, key):
    path = write_campaign(tmp_path, LINKED + "[report]\n" + table + "\n", replications=1, maps=None)
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.key == key
