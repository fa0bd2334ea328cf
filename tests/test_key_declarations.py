"""One declaration per scenario key: its field in missionsim.sections (default, converter, rule,
meaning, unit, label), from which the schema, the reference page and the figures' axis labels
derive."""

from __future__ import annotations

import dataclasses

import pytest

from missionsim import reference
from missionsim.config import SCHEMA, key_label, load_scenario
from missionsim.errors import ConfigError
from missionsim.params import key_doc
from missionsim.sections import SECTIONS, TopLevel, key_declarations


def test_the_schema_is_read_from_the_fields():
    for cls, keys in SCHEMA.values():
        fields = [f for f in dataclasses.fields(cls or TopLevel) if f.name != "params"]
        assert list(keys) == [f.name for f in fields]
        for f in fields:
            assert keys[f.name] == (key_doc(f).convert, key_doc(f).rule)
    assert set(SCHEMA) == {"", *SECTIONS}


def test_the_reference_meanings_are_the_fields():
    declared = key_declarations()
    assert reference.SCENARIO_KEYS == {k: (d.meaning, d.unit) for k, d in declared.items()}
    assert declared["fault.critical"].unit == "fault units"
    assert all(d.meaning for d in declared.values())


def test_changing_a_fields_rule_changes_what_a_scenario_accepts(monkeypatch):
    """The loader checks with the declared rule itself (no copy of it elsewhere)."""
    assert load_scenario({"vehicle": {"sensor_range": 1}}).vehicle.sensor_range == 1
    declared = SCHEMA["vehicle"][1]["sensor_range"]
    monkeypatch.setitem(SCHEMA["vehicle"][1], "sensor_range",
                        (declared[0], lambda x: None if x >= 2 else "must be >= 2 here"))
    with pytest.raises(ConfigError, match="vehicle.sensor_range: must be >= 2 here"):
        load_scenario({"vehicle": {"sensor_range": 1}})


@pytest.mark.parametrize("key,label", [
    ("fault.critical", "fault.critical: critical fault [fault units]"),
    ("fault.p1", "fault.p1: Paris coefficient [-]"),
    ("truth.fault.p1", "truth.fault.p1: Paris coefficient [-]"),
    ("vehicle.sensor_range", "vehicle.sensor_range: sensor range [cells]"),
    ("cost.w_time", "cost.w_time [-]"),
    ("health.measurement_var", "health.measurement_var [fault units^2]"),
    ("fault.rate", "fault.rate"),  # a component's own key: no declaration here
])
def test_axis_labels_of_keys(key, label):
    assert key_label(key) == label
