"""missionsim: prognostics-aware receding-horizon mission planning (AIAA 2011-6294 and beyond).

The engine is imported on first use of a name below (``missionsim.run_mission``), so that
``import missionsim.cli`` stays light: a Ctrl-C while the command starts is caught by the
command line, not shown as a traceback of an import.
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any

from missionsim import presenters
from missionsim.errors import ConfigError, MissionsimError, ResultError

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.campaign import run_campaign
    from missionsim.config import Scenario, load_scenario
    from missionsim.kernel.mission import MissionResult, run_mission

#: The names of the engine, and the modules that hold them.
_LAZY = {"run_campaign": "missionsim.campaign", "Scenario": "missionsim.config",
         "load_scenario": "missionsim.config", "MissionResult": "missionsim.kernel.mission",
         "run_mission": "missionsim.kernel.mission"}


def load(directory: str | os.PathLike) -> Any:
    """A result folder read back: a mission folder as a MissionResult, a campaign folder as a
    :class:`missionsim.report.notebook.CampaignResult` (``runs``, ``summary``, ``plot()``,
    ``save(dir)``, shown as a table and a figure in a notebook)."""
    from missionsim.report.notebook import load as _load

    return _load(directory)


def compare(dirs: Any, out: str | os.PathLike | None = None) -> Any:
    """Mission folders or campaign folders compared: a
    :class:`missionsim.report.compare.Comparison` with ``settings`` (what differs in their
    scenarios, ``--set``s and plugins), ``summary``, ``paired`` (campaigns: the shared cases
    paired on the same map and noise seed) and ``plot()``; written to ``out`` when given."""
    from missionsim.report.compare import compare as _compare

    return _compare(dirs, out)


def _report(name: str) -> Any:
    """The report's function ``name``, imported when first called (it imports matplotlib)."""
    def call(*args: Any, **kwargs: Any) -> Any:
        from missionsim.report import notebook

        return getattr(notebook, name)(*args, **kwargs)
    return call


# A mission result draws and saves itself through the report; the kernel does not import it
for _name in presenters.NAMES:
    presenters.register(_name, _report(_name))
del _name


__all__ = ["ConfigError", "MissionResult", "MissionsimError", "ResultError", "Scenario",
           "compare", "load",
           "load_scenario", "run_campaign", "run_mission"]
__version__ = "0.1.0"


#: Submodules of the public API, imported on first use too (``missionsim.plugins.register``).
_SUBMODULES = ("plugins",)


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"missionsim.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'missionsim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public API (the lazily imported names included), not this module's helpers."""
    return sorted({*__all__, *_SUBMODULES, "__version__"})
