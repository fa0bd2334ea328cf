"""Test plugins for campaigns, loaded in every process through MISSIONSIM_PLUGINS.

``raise_in_run``: a cost function whose construction raises (the run fails, its worker lives).
``exit_in_run``: a cost function whose construction ends its process with ``os._exit(17)``
(the worker dies in the middle of a run).
"""

from __future__ import annotations

import os

from missionsim.hookspecs import hookimpl
from missionsim.planning.costs import WeightedCost


class RaiseInRun(WeightedCost):
    def __init__(self, config):
        raise RuntimeError("boom from the raise_in_run test plugin")


class ExitInRun(WeightedCost):
    def __init__(self, config):
        os._exit(17)


@hookimpl
def missionsim_register_cost_functions(register):
    register("raise_in_run", RaiseInRun)
    register("exit_in_run", ExitInRun)
