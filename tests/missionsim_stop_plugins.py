"""Plugins that stop, hang or give odd columns, loaded through MISSIONSIM_PLUGINS and steered by
``MISSIONSIM_TEST_STOP`` (which campaign workers take over):

* ``exit0``: ``sys.exit(0)`` at the second health tick;
* ``keyboard``: ``raise KeyboardInterrupt`` at the second health tick;
* ``sleep``: every mission sleeps for an hour at its start (a signal or a timer wakes it);
* ``stuck``: a mission whose ``fault.critical`` is 10001 never returns from its start (it
  swallows every exception, a timer's included); one whose ``fault.critical`` is 10002 sleeps
  for an hour; the others run;
* ``kinds``: the summary column ``tag`` is the replication (an int) in even replications and
  text in odd ones (``r<replication>``), read from ``fault.critical`` = 10000 + replication;
* ``huge``: the summary column ``tag`` is 2**70.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from missionsim.hookspecs import hookimpl

ENV = "MISSIONSIM_TEST_STOP"


def _mode() -> str:
    return os.environ.get(ENV, "")


@hookimpl
def missionsim_tick(mission, tick):
    if tick.number == 2 and _mode() == "exit0":
        sys.exit(0)
    if tick.number == 2 and _mode() == "keyboard":
        raise KeyboardInterrupt


@hookimpl
def missionsim_mission_started(mission):
    critical = mission.scenario.fault.critical
    if _mode() == "sleep" or _mode() == "stuck" and critical == 10002.0:
        asleep = os.environ.get("MISSIONSIM_TEST_ASLEEP")  # a file that says it sleeps now
        if asleep:
            Path(asleep).touch()
        time.sleep(3600)
    if _mode() == "stuck" and critical == 10001.0:
        while True:
            try:
                time.sleep(3600)
            except BaseException:  # noqa: B036 - a hook that will not stop
                pass


@hookimpl
def missionsim_mission_finished(mission, summary):
    if _mode() == "huge":
        return {"tag": 2 ** 70}
    if _mode() == "kinds":
        r = int(mission.scenario.fault.critical) - 10000
        return {"tag": r if r % 2 == 0 else f"r{r}"}
    return None
