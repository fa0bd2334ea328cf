"""A component's own scenario keys (``params``): accepted exactly in its section, validated,
round-tripped; everything else is still an unknown key (docs/reference.md, Scenario file)."""

from __future__ import annotations

import pytest

import missionsim
from missionsim import plugins
from missionsim.errors import ConfigError, PluginError
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values
from missionsim.world.estimators import FixedGuess


class Banded(FixedGuess):
    """An estimator with keys of every type."""

    name = "banded"
    params = {
        "width": Param(2, "an int", ge=1),
        "level": Param(0.4, "a float", gt=0.0, lt=1.0),
        "mode": Param("low", "a choice", choices=("low", "high")),
        "strict": Param(False, "a bool"),
        "band": Param((0.1, 0.9), "a list of numbers", ge=0.0),
    }


class BandedPlugin:
    @hookimpl
    def missionsim_register_terrain_estimators(self, register):
        register("banded", Banded)


@pytest.fixture
def banded(missionsim_use):
    missionsim_use(BandedPlugin())


def load(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return missionsim.load_scenario(path)


def test_declared_keys_are_accepted_with_defaults(banded, tmp_path):
    sc = load(tmp_path, '[estimator]\nmethod = "banded"\nwidth = 3\nstrict = true\n')
    values = param_values(sc.estimator, Banded.params)
    assert values == {"width": 3, "level": 0.4, "mode": "low", "strict": True, "band": (0.1, 0.9)}
    assert isinstance(values["width"], int)
    # the resolved scenario lists them in their section, defaults included
    assert sc.to_dict()["estimator"] == {"method": "banded", "guess": 0.55, "width": 3,
                                         "level": 0.4, "mode": "low", "strict": True,
                                         "band": [0.1, 0.9]}


@pytest.mark.parametrize("line,message", [
    ("width = 0", "must be >= 1"),
    ("width = 1.5", "expected an integer"),
    ("level = 1.0", "must be < 1"),
    ("mode = \"mid\"", "must be one of low, high"),
    ("strict = 1", "expected true or false"),
    ("band = [0.2, -1.0]", "item 2 must be >= 0"),
])
def test_declared_keys_are_validated_with_one_line_naming_file_and_key(banded, tmp_path, line,
                                                                       message):
    with pytest.raises(ConfigError) as err:
        load(tmp_path, f'[estimator]\nmethod = "banded"\n{line}\n')
    text = str(err.value)
    assert "\n" not in text and str(tmp_path / "s.toml") in text
    assert f"estimator.{line.split()[0]}" in text and message in text


def test_keys_of_another_component_are_unknown(banded, tmp_path):
    with pytest.raises(ConfigError, match=r"estimator\.width: unknown key"):
        load(tmp_path, '[estimator]\nmethod = "fixed"\nwidth = 3\n')
    with pytest.raises(ConfigError, match=r"estimator\.colour: unknown key .*known: method, "
                                          r"guess, width, level, mode, strict, band"):
        load(tmp_path, '[estimator]\nmethod = "banded"\ncolour = 3\n')


def test_an_unknown_component_is_reported_before_its_keys(tmp_path):
    with pytest.raises(ConfigError) as err:
        load(tmp_path, '[prognosis]\nmethod = "kalman9000"\nsigma = 3\n')
    assert "prognosis.method: unknown prognoser 'kalman9000' (available: adaptive, ekf" in \
        str(err.value)


def test_replace_round_trips_and_a_new_component_drops_the_old_ones_keys(banded):
    sc = missionsim.load_scenario({"estimator": {"method": "banded", "level": 0.7}})
    again = sc.replace(**{"estimator.width": 5})
    assert param_values(again.estimator, Banded.params)["level"] == 0.7
    assert param_values(again.estimator, Banded.params)["width"] == 5
    fixed = sc.replace(**{"estimator.method": "fixed"})
    assert fixed.estimator.params == ()
    with pytest.raises(ConfigError, match="estimator.level: unknown key"):
        sc.replace(**{"estimator.method": "fixed", "estimator.level": 0.7})


def test_builtin_components_declare_their_keys():
    sc = missionsim.load_scenario({"fault": {"model": "exponential", "rate": 0.02},
                                   "prognosis": {"method": "particle", "particles": 200,
                                                 "resample_threshold": 0.3},
                                   "cost": {"method": "chance", "epsilon": 0.01}})
    assert dict(sc.fault.params)["rate"] == 0.02
    assert dict(sc.prognosis.params) == {"resample_threshold": 0.3}
    assert dict(sc.cost.params) == {"epsilon": 0.01}
    # p1..p3 stay built-in keys of [fault] for every model (the exponential model ignores them)
    assert sc.fault.p1 == 5e-5
    with pytest.raises(ConfigError, match="fault.rate: must be > 0"):
        missionsim.load_scenario({"fault": {"model": "exponential", "rate": 0.0}})
    with pytest.raises(ConfigError, match="cost.epsilon: unknown key"):
        missionsim.load_scenario({"cost": {"method": "weighted", "epsilon": 0.01}})


def test_a_component_may_not_shadow_a_builtin_key(missionsim_use):
    class Shadow(FixedGuess):
        params = {"guess": Param(0.3)}

    class NotAParam(FixedGuess):
        params = {"width": 3}

    for factory, message in ((Shadow, "built-in key"), (NotAParam, "must be a missionsim")):
        class Plugin:
            @hookimpl
            def missionsim_register_terrain_estimators(self, register, factory=factory):
                register("bad", factory)
        with pytest.raises(PluginError, match=message):
            missionsim_use(Plugin())
    plugins.reset()


def test_cli_exit_2_on_a_bad_plugin_key(tmp_path, capsys):
    from missionsim.cli import main

    path = tmp_path / "s.toml"
    path.write_text('[fault]\nmodel = "exponential"\nrate = -1\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "fault.rate" in err and "s.toml" in err


class Tabled(FixedGuess):
    """An estimator with a table-valued key and a key that takes a table by name."""

    name = "tabled"
    params = {
        "settings": Param({"depth": 2}, "a table, handed over as it is"),
        "noise": Param(0.0, "a number, or a table of numbers by name", ge=0.0, by_name=True),
    }


class TabledPlugin:
    @hookimpl
    def missionsim_register_terrain_estimators(self, register):
        register("tabled", Tabled)


def test_a_table_valued_key_is_read_frozen_recorded_and_reached_by_dotted_keys(
        missionsim_use, tmp_path):
    from missionsim.params import Table, plain

    missionsim_use(TabledPlugin())
    sc = load(tmp_path, '[estimator]\nmethod = "tabled"\nnoise = { a = 0.5, b = 1 }\n'
                        '[estimator.settings]\ndepth = 3\nname = "x"\nx0 = { q = 1.5 }\n'
                        'levels = [1, 2]\n')
    values = param_values(sc.estimator, Tabled.params)
    assert isinstance(values["settings"], Table) and isinstance(values["noise"], Table)
    assert plain(values["settings"]) == {"depth": 3, "name": "x", "x0": {"q": 1.5},
                                         "levels": [1, 2]}
    assert dict(values["noise"]) == {"a": 0.5, "b": 1.0}
    same = load(tmp_path, '[estimator]\nmethod = "tabled"\nnoise = { b = 1, a = 0.5 }\n'
                          '[estimator.settings]\ndepth = 3\nname = "x"\nx0 = { q = 1.5 }\n'
                          'levels = [1, 2]\n')
    assert same == sc and hash(same) == hash(sc)  # frozen: compared and hashed by value
    d = sc.to_dict()["estimator"]
    assert d["settings"]["x0"] == {"q": 1.5} and d["noise"] == {"a": 0.5, "b": 1.0}
    # the default is a Table too; a dotted key reaches inside the table
    assert param_values(load(tmp_path, '[estimator]\nmethod = "tabled"\n').estimator,
                        Tabled.params)["settings"] == {"depth": 2}
    again = sc.replace(**{"estimator.settings.x0.q": 2.5})
    assert param_values(again.estimator, Tabled.params)["settings"]["x0"]["q"] == 2.5


@pytest.mark.parametrize("line,message", [
    ("settings = 3", "estimator.settings: expected a table, got int 3"),
    ("settings = { depth = inf }", "estimator.settings: depth: must be finite"),
    ("noise = -1.0", "estimator.noise: must be >= 0"),
    ("noise = { a = -1.0 }", "estimator.noise: a: must be >= 0"),
    ('noise = { a = "x" }', "estimator.noise: a: expected a number"),
])
def test_bad_tables_are_one_line_errors(missionsim_use, tmp_path, line, message):
    missionsim_use(TabledPlugin())
    with pytest.raises(ConfigError) as err:
        load(tmp_path, f'[estimator]\nmethod = "tabled"\n{line}\n')
    assert message in str(err.value) and "\n" not in str(err.value)
