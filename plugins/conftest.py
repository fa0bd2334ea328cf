"""The kit's fixtures (missionsim.testing) come from missionsim's ``pytest11`` entry point once
missionsim is installed; from a bare source tree this registers them instead."""

from __future__ import annotations


def pytest_configure(config):
    pm = config.pluginmanager
    if not any(getattr(p, "__name__", None) == "missionsim.testing" for p in pm.get_plugins()):
        pm.import_plugin("missionsim.testing")
