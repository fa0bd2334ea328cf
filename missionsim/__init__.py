"""missionsim: prognostics-aware receding-horizon mission planning (AIAA 2011-6294 and beyond)."""

from missionsim.campaign import run_campaign
from missionsim.config import Scenario, load_scenario
from missionsim.errors import ConfigError, MissionsimError
from missionsim.kernel.mission import MissionResult, run_mission

__all__ = ["ConfigError", "MissionResult", "MissionsimError", "Scenario", "load_scenario",
           "run_campaign", "run_mission"]
__version__ = "0.1.0"
