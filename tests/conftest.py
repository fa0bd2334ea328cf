"""The kit's fixtures (missionsim.testing) come from missionsim's ``pytest11`` entry point once
missionsim is installed; from a bare source tree this registers them instead.

The suite runs on pytest-xdist workers (``-n 2`` in pyproject's ``addopts``; ``-n 0`` runs it in
one process).  Before the workers start, the controller warms numba's on-disk cache once with
``missionsim compile``'s small missions (missionsim.precompile), its groups two processes at
a time, so that the workers load the kernels instead of both compiling the same ones at
once.  The warm-up runs while the workers start and collect; the controller hands out the first
test once it has finished.

Python's bytecode is written (``sys.dont_write_bytecode = False``, also for the subprocesses),
even where ``PYTHONDONTWRITEBYTECODE`` is set: without the ``__pycache__`` files every pytest
process (the controller, each worker, each ``python -m pytest`` or ``python -m missionsim`` a test
starts) compiles missionsim's source again and pytest rewrites the assertions of every test
module again, ~7 s of CPU in each collecting process.  They go where Python always puts them
(``__pycache__`` folders, ignored by git) and change nothing that runs.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

# The Ctrl-C tests send SIGINT to the programs they start.  A suite started in the background by
# a shell without job control inherits SIGINT ignored, and so would every program it starts
# (an ignored signal survives exec): catch it here, and they start with the default again.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

def pytest_configure(config):
    pm = config.pluginmanager
    if not any(getattr(p, "__name__", None) == "missionsim.testing" for p in pm.get_plugins()):
        pm.import_plugin("missionsim.testing")
    if _is_xdist_controller(config):
        config._missionsim_warm_up = _warm_compiled_cache()


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_node_collection_finished(node, ids):
    """The controller's hook once a worker has collected: no test goes out before the warm-up
    has finished (a failure there is left to the tests to report)."""
    warm_up = getattr(node.config, "_missionsim_warm_up", None)
    if warm_up is not None:
        try:
            warm_up.wait(timeout=600)
        except subprocess.TimeoutExpired:
            warm_up.kill()
            warm_up.wait()
        node.config._missionsim_warm_up = None


def pytest_unconfigure(config):
    warm_up = getattr(config, "_missionsim_warm_up", None)
    if warm_up is not None:  # no worker collected (an error before)
        warm_up.kill()
        warm_up.wait()


def _is_xdist_controller(config) -> bool:
    """Whether this process hands tests out to xdist workers (and runs none itself)."""
    if hasattr(config, "workerinput"):
        return False
    n = getattr(config.option, "numprocesses", None)
    return bool(n) and getattr(config.option, "dist", "no") != "no"


def _warm_compiled_cache() -> subprocess.Popen:
    """Start ``missionsim compile``'s warm-up (missionsim.precompile: its groups of components,
    two processes at once) in a subprocess of this checkout."""
    from missionsim.precompile import python

    return python("from missionsim.precompile import compile_kernels; compile_kernels(2)")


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


@pytest.fixture
def small_shards(monkeypatch):
    """Shards of 3 runs, one every 3 runs however slowly they run (the shard tests)."""
    from missionsim.campaign import shards, store

    monkeypatch.setattr(shards, "SHARD_RUNS", 3)
    monkeypatch.setattr(store, "FLUSH_SECONDS", 1e9)


@pytest.fixture
def figures_laid_out_not_rendered():
    """``campaign_kit.figures_laid_out_not_rendered`` for the whole test."""
    from campaign_kit import figures_laid_out_not_rendered as laid_out

    with laid_out():
        yield
