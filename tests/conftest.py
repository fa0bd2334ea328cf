"""The kit's fixtures (missionsim.testing) come from missionsim's ``pytest11`` entry point once
missionsim is installed; from a bare source tree this registers them instead."""

from __future__ import annotations

import pytest


def pytest_configure(config):
    pm = config.pluginmanager
    if not any(getattr(p, "__name__", None) == "missionsim.testing" for p in pm.get_plugins()):
        pm.import_plugin("missionsim.testing")


@pytest.fixture(scope="session")
def fault_campaign(tmp_path_factory):
    """The fault-injection tests' campaign (tests/fault_kit.py) and its uninterrupted run."""
    from fault_kit import N_RUNS, write_inputs

    from missionsim.campaign import execute_campaign

    path = write_inputs(tmp_path_factory.mktemp("faults"))
    done = execute_campaign(path, workers=2, out=path.parent / "reference", progress="quiet")
    assert done.failed == 0 and len(done.runs) == N_RUNS
    return path, done


@pytest.fixture(scope="session")
def fault_inputs(fault_campaign):
    """The campaign file of the fault-injection tests (scenario.toml and map.csv beside it)."""
    return fault_campaign[0]


@pytest.fixture(scope="session")
def fault_reference(fault_campaign):
    """The uninterrupted campaign's folder and rows."""
    done = fault_campaign[1]
    return done.out, done.runs
