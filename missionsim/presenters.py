"""How a mission's result is drawn and saved: a table of functions, filled by the package.

:class:`missionsim.kernel.mission.MissionResult` offers its users ``plot()``,
``plot_prognosis()``, ``plot_calibration()``, ``save(dir)`` and a notebook view, but drawing and
saving belong to the report (:mod:`missionsim.report.notebook`), which imports the kernel: the
kernel does not import the report, not even on demand.  The result asks this table for the
function by name; the package registers the report's functions here where it assembles its
public API (``missionsim/__init__.py``), each importing the report when first called.  This
module imports nothing of missionsim.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

#: what a result can be asked for, by the report function that does it
NAMES = ("mission_figure", "prognosis_figure", "calibration_figure", "path_axes", "fault_axes",
         "save_mission", "mission_html")

_TABLE: dict[str, Callable[..., Any]] = {}


def register(name: str, function: Callable[..., Any]) -> None:
    """Make ``function`` the one that does ``name`` (one of :data:`NAMES`)."""
    if name not in NAMES:
        raise ValueError(f"no presenter is called {name!r}; expected one of {', '.join(NAMES)}")
    _TABLE[name] = function


def present(name: str, *args: Any, **kwargs: Any) -> Any:
    """Call the function registered for ``name`` with ``args`` and ``kwargs``."""
    return _TABLE[name](*args, **kwargs)
