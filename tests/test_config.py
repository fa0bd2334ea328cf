"""Scenario files (docs/reference.md, Scenario file): defaults, round trip, and one clear error
per bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import missionsim.plugins
from missionsim.config import (
    CostConfig,
    MapConfig,
    PrognosisConfig,
    Scenario,
    VehicleConfig,
    apply_overrides,
    load_scenario,
    scenario_from_mapping,
)
from missionsim.errors import ConfigError

FAKE_PLUGINS = {"fault_model": ["paris"], "prognoser": ["ekf"],
                "terrain_estimator": ["fixed", "running_average"], "cost_function": ["weighted"]}


@pytest.fixture(autouse=True)
def fake_plugins(monkeypatch):
    """The default registry restricted to FAKE_PLUGINS (the scenario's names come from it)."""
    pm = missionsim.plugins.get_plugin_manager(load_entry_points=False)
    real = missionsim.plugins.collect(pm)
    fake = missionsim.plugins.Registry(
        {kind: {n: real.get(kind, n) for n in names} for kind, names in FAKE_PLUGINS.items()},
        dict(real.owners), real.pm)
    monkeypatch.setattr(missionsim.plugins, "registry", lambda: fake)
    return fake


FULL = """\
name = "paper-s1-time"
seed = 1
[map]
width = 20
height = 16
seed = 7
terrain_values = [0.1, 0.35, 0.55, 0.75, 1.0]
probabilities = [0.2, 0.2, 0.2, 0.2, 0.2]
obstacle = 1.0
[vehicle]
start = [3, 2]
goal = [18, 15]
speeds = [0.2, 0.25, 0.4]
sensor_range = 4
[fault]
model = "paris"
p1 = 5e-5
p2 = 0.5
p3 = 3.0
initial_mean = 0.0
initial_var = 0.01
process_var = 0.01
critical = 500.0
[health]
dt = 1.0
measurement = "gaussian"
measurement_var = 0.01
[prognosis]
method = "ekf"
risk = 0.95
particles = 1000
[estimator]
method = "fixed"
guess = 0.55
[cost]
method = "weighted"
w_time = 1.0
w_terrain = 0.0
w_prognosis = 0.0
[limits]
max_steps = 10000
"""


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_equal_spec():
    s = Scenario()
    assert (s.name, s.seed) == ("scenario", 1)
    assert s.map == MapConfig(20, 16, 7, (0.1, 0.35, 0.55, 0.75, 1.0), None, 1.0, None)
    assert s.vehicle == VehicleConfig((3, 2), (18, 15), (0.2, 0.25, 0.4), 4)
    f = s.fault
    assert (f.model, f.p1, f.p2, f.p3) == ("paris", 5e-5, 0.5, 3.0)
    assert (f.initial_mean, f.initial_var, f.process_var, f.critical) == (0.0, 0.01, 0.01, 500.0)
    assert (s.health.dt, s.health.measurement, s.health.measurement_var) == (1.0, "gaussian", 0.01)
    assert (s.prognosis.method, s.prognosis.risk, s.prognosis.particles) == ("ekf", 0.95, 1000)
    assert (s.estimator.method, s.estimator.guess) == ("fixed", 0.55)
    assert s.cost == CostConfig("weighted", 1.0, 0.0, 0.0)
    assert s.limits.max_steps == 10000


def test_empty_file_gives_defaults_and_stem_name(tmp_path):
    s = load_scenario(write(tmp_path, "", "my-run.toml"))
    assert s.name == "my-run"
    # the defaults, with the default prognoser's own key at its default
    assert s == Scenario(name="my-run",
                         prognosis=PrognosisConfig(params=(("implementation", "compiled"),)))
    assert s.source == (tmp_path / "my-run.toml").absolute()
    assert load_scenario({}).name == "scenario"


def test_full_file_matches_defaults_and_round_trips(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    assert s.name == "paper-s1-time"
    assert s.map.probabilities == (0.2,) * 5
    # the EKF's own key at its default (prognosis.implementation)
    assert s == Scenario(name="paper-s1-time", map=MapConfig(probabilities=(0.2,) * 5),
                         prognosis=PrognosisConfig(params=(("implementation", "compiled"),)))
    d = s.to_dict()
    assert "source" not in d
    assert json.loads(json.dumps(d)) == d
    assert d["vehicle"]["start"] == [3, 2]
    assert scenario_from_mapping(d, None) == s
    assert load_scenario(d) == s


def test_types_are_normalised():
    s = load_scenario({"vehicle": {"speeds": [1, 2]}, "fault": {"p3": 3}})
    assert s.vehicle.speeds == (1.0, 2.0) and isinstance(s.vehicle.speeds[0], float)
    assert isinstance(s.fault.p3, float)


def test_map_file_resolved_relative_to_scenario_folder(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "m.csv").write_text("0.1,0.1\n0.1,0.1\n")
    sub = tmp_path / "scen"
    sub.mkdir()
    path = write(sub, '[map]\nfile = "../maps/m.csv"\n[vehicle]\nstart = [0, 0]\ngoal = [90, 90]\n')
    monkeypatch.chdir(tmp_path / "maps")  # cwd must not matter
    s = load_scenario(path)
    assert s.map.file.is_absolute()
    assert s.map.file.resolve() == (tmp_path / "maps" / "m.csv").resolve()
    assert s.vehicle.goal == (90, 90)  # not checked against width/height with a map file
    again = scenario_from_mapping(s.to_dict(), None)  # absolute path survives the round trip
    assert again.map.file == s.map.file
    # a mapping source resolves relative to cwd
    assert load_scenario({"map": {"file": "m.csv"}}).map.file.resolve() == s.map.file.resolve()


def test_replace_with_dotted_keys(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    t = s.replace(**{"cost.w_time": 0.5, "cost.w_prognosis": 0.5, "map.seed": 99, "seed": 3})
    assert (t.cost.w_time, t.cost.w_prognosis, t.map.seed, t.seed) == (0.5, 0.5, 99, 3)
    assert s.cost.w_time == 1.0  # the original is unchanged
    assert t.source == s.source and t.name == s.name
    with pytest.raises(ConfigError) as e:
        s.replace(**{"cost.w_tme": 0.5})
    assert "cost.w_tme" in str(e.value) and "unknown key" in str(e.value)
    assert str(s.source) in str(e.value)
    with pytest.raises(ConfigError, match="cost: w_time"):
        s.replace(**{"cost.w_time": 0.5})  # weights no longer sum to 1
    with pytest.raises(ConfigError, match="name.x"):
        s.replace(**{"name.x": 1})


def test_apply_overrides_copies():
    data = {"map": {"seed": 1}}
    out = apply_overrides(data, {"map.seed": 2, "cost.w_time": 1.0})
    assert out == {"map": {"seed": 2}, "cost": {"w_time": 1.0}}
    assert data == {"map": {"seed": 1}}


# (TOML snippet, expected dotted key, a fragment the message must contain)
BAD = [
    ("nmae = 'x'", "nmae", "unknown key (did you mean 'name'?"),
    ("[mapp]\nwidth = 3", "mapp", "unknown section"),
    ("[cost]\nw_tme = 1.0", "cost.w_tme", "known: method, w_time, w_terrain, w_prognosis"),
    ("map = 3", "map", "must be a table"),
    ("[map]\nwidth = true", "map.width", "expected an integer"),
    ("[map]\nwidth = 20.0", "map.width", "expected an integer"),
    ("[map]\nwidth = 0", "map.width", ">= 1"),
    ("[map]\nwidth = 100001", "map.width", "<= 100000"),
    ("[fault]\np1 = 'big'", "fault.p1", "expected a number"),
    ("[fault]\np1 = nan", "fault.p1", "finite"),
    ("[fault]\ncritical = inf", "fault.critical", "finite"),
    ("[fault]\np2 = 1.0", "fault.p2", "< 1"),
    ("[fault]\np1 = 0", "fault.p1", "> 0"),
    ("[fault]\ninitial_var = -0.1", "fault.initial_var", ">= 0"),
    ("[prognosis]\nrisk = 1.0", "prognosis.risk", "< 1"),
    ("[prognosis]\nparticles = 5", "prognosis.particles", ">= 10"),
    ("[health]\nmeasurement = 'laser'", "health.measurement", "gaussian, paper"),
    ("[health]\ndt = 0", "health.dt", "> 0"),
    ("[cost]\nw_time = 0.5\nw_terrain = 0.4", "cost", "w_time + w_terrain + w_prognosis"),
    ("[cost]\nw_time = 1.5\nw_terrain = -0.5", "cost.w_terrain", ">= 0"),
    ("[vehicle]\nspeeds = [0.2, -0.4]", "vehicle.speeds", "item 2 must be > 0"),
    ("[vehicle]\nspeeds = []", "vehicle.speeds", "must not be empty"),
    ("[vehicle]\nspeeds = [0.2, 0.2]", "vehicle.speeds", "repeat"),
    ("[vehicle]\nspeeds = [0.2, 'x']", "vehicle.speeds", "item 2: expected a number"),
    ("[vehicle]\nstart = [3]", "vehicle.start", "2 items"),
    ("[vehicle]\nstart = [3.0, 2]", "vehicle.start", "expected an integer"),
    ("[vehicle]\nstart = [25, 2]", "vehicle.start",
     "[25, 2] is off the 20x16 map (nodes 0..20, 0..16)"),
    ("[vehicle]\ngoal = [3, 2]", "vehicle.goal", "equals vehicle.start"),
    ("[vehicle]\nsensor_range = 0", "vehicle.sensor_range", ">= 1"),
    ("[map]\nfile = 'nope.csv'", "map.file", "map file not found"),
    ("[map]\nprobabilities = [0.5, 0.5]", "map.probabilities", "has 2 values"),
    ("[map]\nprobabilities = [0.2, 0.2, 0.2, 0.2, 0.3]", "map.probabilities", "sum to 1"),
    ("[map]\nterrain_values = [1.0, 2.0]", "map.terrain_values", "obstacle"),
    ("[map]\nobstacle = 0", "map.obstacle", "> 0"),
    ("[cost]\nmethod = 'foo'", "cost.method", "unknown cost function 'foo' (available: weighted)"),
    ("[estimator]\nmethod = 'oracle'", "estimator.method", "available: fixed, running_average"),
    ("[fault]\nmodel = 'weibull'", "fault.model", "unknown fault model 'weibull'"),
    ("[prognosis]\nmethod = 'particle'", "prognosis.method", "(available: ekf)"),
    ("name = ''", "name", "non-empty"),
    ("name = 'a/b'", "name", "path separator"),
    ("seed = -1", "seed", ">= 0"),
    ("[limits]\nmax_steps = 0", "limits.max_steps", ">= 1"),
]


@pytest.mark.parametrize(("text", "key", "fragment"), BAD, ids=[b[1] + ":" + b[2][:20] for b in BAD])
def test_bad_input_names_file_and_key(tmp_path, text, key, fragment):
    path = write(tmp_path, text + "\n")
    with pytest.raises(ConfigError) as e:
        load_scenario(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: {key}: "), msg
    assert fragment in msg, msg
    assert "\n" not in msg
    assert e.value.key == key


def test_malformed_toml(tmp_path):
    path = write(tmp_path, "[map\nwidth = 3\n")
    with pytest.raises(ConfigError) as e:
        load_scenario(path)
    assert str(e.value).startswith(f"{path}: malformed TOML: ")
    assert "line 1" in str(e.value)


def test_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as e:
        load_scenario(path)
    assert str(e.value).startswith(f"{path}: cannot read scenario file: ")


def test_mapping_errors_name_placeholder_file():
    with pytest.raises(ConfigError) as e:
        load_scenario({"cost": {"w_time": float("nan")}})
    assert str(e.value).startswith("<scenario>: cost.w_time: ")


def test_map_file_skips_random_map_checks(tmp_path):
    (tmp_path / "m.csv").write_text("0.1,0.1\n0.1,0.1\n")
    s = load_scenario(write(tmp_path, "[map]\nfile = 'm.csv'\nobstacle = 0.9\n"
                            "[vehicle]\nstart = [0, 0]\ngoal = [2, 2]\n"))
    assert s.map.file == (tmp_path / "m.csv").absolute()
    assert "width" not in s.to_dict()["map"]  # the file's size, not the default's
    assert load_scenario(s.to_dict()) == s
