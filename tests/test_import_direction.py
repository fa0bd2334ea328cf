"""Imports run one way: config -> plugins -> hookspecs, and the leaf modules import nothing of
missionsim (but errors; the sections declare their keys with the params' converters and rules)."""

from __future__ import annotations

import subprocess
import sys

import pytest

LEAVES = {"missionsim.hookspecs": set(), "missionsim.params": set(), "missionsim.kinds": set(),
          "missionsim.sections": {"missionsim.params"}, "missionsim.contracts": set(),
          "missionsim.presenters": set()}
#: what importing the package itself loads: its __init__, the errors and the presenter table
ROOT = {"missionsim", "missionsim.errors", "missionsim.presenters"}


def _loaded_after(module: str) -> set[str]:
    code = (f"import sys; import {module}; "
            "print(' '.join(m for m in sys.modules if m.startswith('missionsim')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_plugins_do_not_import_the_scenario_loader():
    loaded = _loaded_after("missionsim.plugins")
    assert not any(m == "missionsim.config" or m.startswith("missionsim.config.")
                   for m in loaded), sorted(loaded)


@pytest.mark.parametrize("module", sorted(LEAVES))
def test_leaf_modules_import_nothing_of_missionsim(module):
    loaded = _loaded_after(module) - ROOT - {module}
    assert loaded == LEAVES[module], sorted(loaded)


def test_one_kind_table():
    from missionsim import config, kinds, plugins

    assert plugins.KINDS == {k.name: (k.hook, k.dotted) for k in kinds.KIND_TABLE}
    assert config.PLUGIN_KEYS == {k.dotted: (k.name, k.words) for k in kinds.KIND_TABLE}


def test_loading_builds_no_registry_when_given_one(monkeypatch):
    from missionsim import config, plugins

    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    monkeypatch.setattr(plugins, "_REGISTRY", None)
    scenario = config.load_scenario({"cost": {"method": "chance", "epsilon": 0.01}}, reg)
    assert dict(scenario.cost.params) == {"epsilon": 0.01}
    assert plugins._REGISTRY is None
