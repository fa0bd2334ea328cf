"""Fault-injection plugins, loaded in every process through MISSIONSIM_PLUGINS and steered by
environment variables (which campaign workers take over):

* ``MISSIONSIM_TEST_KILL_ONCE=<marker path>``: the first mission a *worker* starts SIGKILLs
  that worker, once (the marker file says it happened);
* ``MISSIONSIM_TEST_SLOW=<seconds>``: every mission sleeps that long at its start;
* ``from_file``: a terrain estimator whose guess is the number in the file of its own key
  ``estimator.guess_file`` (a plugin-provided input file, named by ``input_files``).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from pathlib import Path

from missionsim.hookspecs import hookimpl
from missionsim.params import Param
from missionsim.world.estimators import FixedGuess, below_obstacle


@hookimpl
def missionsim_mission_started(mission):
    delay = os.environ.get("MISSIONSIM_TEST_SLOW")
    if delay:
        time.sleep(float(delay))
    marker = os.environ.get("MISSIONSIM_TEST_KILL_ONCE")
    if marker and multiprocessing.parent_process() is not None:
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            return
        os.kill(os.getpid(), signal.SIGKILL)


class GuessFromFile(FixedGuess):
    """The fixed guess, read from a file."""

    name = "from_file"
    params = {"guess_file": Param("guess.txt", "file holding the guess (a number)")}

    def __init__(self, config) -> None:
        self.guess = float(Path(dict(config.params)["guess_file"]).read_text())

    @staticmethod
    def input_files(config):
        return [dict(config.params)["guess_file"]]

    def estimate(self, terrain, observed, obstacle):
        return below_obstacle(self.guess, obstacle)


@hookimpl
def missionsim_register_terrain_estimators(register):
    register("from_file", GuessFromFile)
