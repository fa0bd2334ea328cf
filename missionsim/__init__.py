"""missionsim: prognostics-aware receding-horizon mission planning (AIAA 2011-6294 and beyond)."""

from missionsim.campaign import run_campaign
from missionsim.config import Scenario, load_scenario
from missionsim.errors import ConfigError, MissionsimError
from missionsim.kernel.mission import MissionResult, run_mission


def load(directory):
    """A result folder read back: a mission folder as a MissionResult, a campaign folder as a
    :class:`missionsim.report.notebook.CampaignResult` (``runs``, ``summary``, ``plot()``,
    ``save(dir)``, shown as a table and a figure in a notebook)."""
    from missionsim.report.notebook import load as _load

    return _load(directory)


__all__ = ["ConfigError", "MissionResult", "MissionsimError", "Scenario", "load",
           "load_scenario", "run_campaign", "run_mission"]
__version__ = "0.1.0"
