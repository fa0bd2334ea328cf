"""The Ishigami function as a mission's outcome, for the design tests; loaded in every process
through MISSIONSIM_PLUGINS.

``estimator.method = "ishigami"`` is the fixed-guess estimator with three own keys, ``x1``,
``x2``, ``x3`` in [-π, π]; an observer adds the summary column ``ishigami`` =
sin x1 + 7 sin² x2 + 0.1 x3⁴ sin x1 of the mission's scenario.  A design over the three keys
then runs real missions through the campaign (expansion, workers, the store, the report) and
its Sobol' indices are the Ishigami function's.
"""

from __future__ import annotations

import math

from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values
from missionsim.world.estimators import FixedGuess

A, B = 7.0, 0.1


def ishigami(x1: float, x2: float, x3: float) -> float:
    return math.sin(x1) + A * math.sin(x2) ** 2 + B * x3 ** 4 * math.sin(x1)


class IshigamiGuess(FixedGuess):
    name = "ishigami"
    params = {f"x{i}": Param(0.0, f"Ishigami input x{i}", ge=-math.pi, le=math.pi)
              for i in (1, 2, 3)}


@hookimpl
def missionsim_register_terrain_estimators(register):
    register("ishigami", IshigamiGuess)


@hookimpl
def missionsim_mission_finished(mission, summary):
    config = mission.scenario.estimator
    if config.method != "ishigami":
        return None
    x = param_values(config, IshigamiGuess.params)
    return {"ishigami": ishigami(x["x1"], x["x2"], x["x3"])}
