"""One declaration per output metric: its name, label, unit, direction and format.

A metric is a numeric column of a mission's summary (``summary.json``, a campaign's
``runs.parquet``) or of a campaign's summary (``success_rate``).  Its :class:`Metric` is what
every reader of the number uses: the terminal tables (``missionsim run``, ``missionsim
campaign``), the report's figures and HTML summary, the paired comparisons (``paired.csv``:
the win rate counts the pairs where the case is *better* in the metric's direction), ``missionsim
compare`` and docs/reference.md.  The built-in metrics are declared here and registered through
the same hook a plugin uses, ``missionsim_register_metrics`` (docs/plugins.md); a plugin that adds
a summary column (``missionsim_mission_finished``) declares it there.  Look a metric up with
:func:`missionsim.plugins.metric`, which knows the plugins' declarations too.

This module imports nothing of missionsim but the hook marker.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from missionsim.hookspecs import hookimpl

__all__ = ["BUILTIN", "DIRECTIONS", "Metric", "metric_problem"]

#: What a metric's direction may be: lower is better, higher is better, or neither (None: the
#: metric describes, it does not rank; no win rate is computed for it).
DIRECTIONS = ("lower", "higher", None)


@dataclass(frozen=True)
class Metric:
    """A metric's declaration.

    ``label``: a few words for headings and axes (``"path length"``); ``unit``: in words or
    symbols, ``""`` for a pure number (``"cells"``, ``"s"``, ``"fraction"``); ``direction``: one
    of :data:`DIRECTIONS`; ``format``: a :meth:`str.format` pattern for one value
    (``"{:.2f}"``); ``doc``: its meaning (docs/reference.md); ``share``: a 0/1 flag per mission
    whose mean is a share (its interval is a proportion's, never outside [0, 1]); ``table``:
    shown in the terminal tables and the report's summary table (a plugin's metric is, unless
    it says otherwise); ``declared``: False for a column nobody declared (looked up by name
    only: its label is its name and its direction unknown).
    """

    name: str
    label: str
    unit: str = ""
    direction: str | None = "lower"
    format: str = "{:.4g}"
    doc: str = ""
    share: bool = False
    table: bool = True
    declared: bool = True

    @property
    def heading(self) -> str:
        """The label with its unit, e.g. ``path length [cells]``: a column heading or an axis
        label."""
        return f"{self.label} [{self.unit}]" if self.unit else self.label

    @property
    def axis(self) -> str:
        """The label of a figure's axis: the heading, ``[-]`` for a declared pure number (every
        axis carries its unit)."""
        if self.unit or not self.declared:
            return self.heading
        return f"{self.label} [-]"

    def text(self, value: Any) -> str:
        """One value in the metric's format (``–`` for a missing one)."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            return str(value)
        if not math.isfinite(x):
            return "–"
        return self.format.format(x)

    @property
    def better(self) -> str:
        """What a better value is, in words: ``lower``, ``higher``, or ``not ranked``."""
        return self.direction or "not ranked"


def undeclared(name: str) -> Metric:
    """The declaration of a column nobody declared: its name as its label, no unit, and lower
    taken as better (as the report did before metrics were declared; every heading that
    depends on it says "lower", and ``declared`` is False)."""
    return Metric(name, name, direction="lower", table=False, declared=False)


def metric_problem(metric: Metric) -> str | None:
    """Why ``metric`` is not a valid declaration, or None."""
    if not isinstance(metric.name, str) or not metric.name:
        return f"its name must be a non-empty string, got {metric.name!r}"
    if not isinstance(metric.label, str) or not metric.label.strip():
        return f"its label must be a non-empty string, got {metric.label!r}"
    if not isinstance(metric.unit, str):
        return f"its unit must be a string ('' for a pure number), got {metric.unit!r}"
    if metric.direction not in DIRECTIONS:
        return (f"its direction must be 'lower', 'higher' or None, got "
                f"{metric.direction!r}")
    try:
        if not isinstance(metric.format, str):
            raise TypeError
        metric.format.format(1.5)
    except (TypeError, ValueError, IndexError, KeyError):
        return f"its format must format one number, e.g. '{{:.3g}}', got {metric.format!r}"
    return None


def _m(name: str, label: str, unit: str, direction: str | None, fmt: str, doc: str,
       share: bool = False, table: bool = False) -> Metric:
    return Metric(name, label, unit, direction, fmt, doc, share, table)


#: The built-in metrics, in the order of a mission's summary (then the campaign's and report's).
BUILTIN: dict[str, Metric] = {m.name: m for m in (
    _m("path_length", "path length", "cells", "lower", "{:.2f}", "length driven", table=True),
    _m("mission_time", "mission time", "s", "lower", "{:.1f}",
       "arrival time (or the end time when the goal was not reached)", table=True),
    _m("travel_steps", "travel steps", "ticks", "lower", "{:.1f}", "health ticks", table=True),
    _m("terrain_cost", "terrain cost", "terrain x cells", "lower", "{:.2f}",
       "sum of terrain x length driven", table=True),
    _m("damage", "damage drive K", "", "lower", "{:.4g}",
       "the fault model's damage drive applied (Paris: p1 sum L^p3 dt)"),
    _m("fault_eom_mean", "estimated fault at end", "fault units", "lower", "{:.3f}",
       "the estimate of the fault at the end"),
    _m("fault_eom_var", "variance of the estimated fault at end", "fault units^2", None,
       "{:.4f}", "its variance"),
    _m("fault_eom_true", "true fault at end", "fault units", "lower", "{:.1f}",
       "the true fault at the end", table=True),
    _m("replans", "replans", "", None, "{:.0f}", "replanning points"),
    _m("infeasible_replans", "infeasible replans", "", "lower", "{:.0f}",
       "replans where no plan was feasible"),
    _m("accomplished", "mission accomplished", "fraction", "higher", "{:.3f}",
       "1 - d(end)/d(start), d the corner-graph distance to the goal on the true map; 1 at the "
       "goal"),
    _m("coverage", "FVaR coverage", "fraction", None, "{:.3f}",
       "share of the mission's replans whose FVaR_alpha (plan_fvar) covered the true end fault, "
       "among those where it is known (plans.parquet covered); calibrated at alpha, so neither "
       "direction is better"),
    _m("pit_first", "PIT at the first replan", "", None, "{:.3f}",
       "PIT of the true end fault at the first replan (plans.parquet pit)"),
    _m("pit_mid", "PIT at the middle replan", "", None, "{:.3f}",
       "PIT at the middle replan (row replans // 2)"),
    _m("pit_last", "PIT at the last replan", "", None, "{:.3f}", "PIT at the last replan"),
    _m("covered_first", "covered at the first replan", "fraction", None, "{:.3f}",
       "covered at the first replan: 1 or 0, NaN when unknown", share=True),
    _m("covered_mid", "covered at the middle replan", "fraction", None, "{:.3f}",
       "covered at the middle replan (row replans // 2)", share=True),
    _m("covered_last", "covered at the last replan", "fraction", None, "{:.3f}",
       "covered at the last replan", share=True),
    _m("sharpness_first", "sharpness at the first replan", "", None, "{:.3f}",
       "plan_fvar at the first replan / the true end fault (goal_reached and a positive truth, "
       "else NaN); 1 is the sharpest that covers"),
    _m("rul_coverage", "RUL coverage", "fraction", None, "{:.3f}",
       "end_of_life: share of replans whose true RUL was at or after the predicted plan_rul "
       "(plans.parquet rul_covered); else NaN"),
    _m("rul_alpha_lambda", "RUL alpha-lambda accuracy", "fraction", "higher", "{:.3f}",
       "end_of_life: ProgPy's alpha-lambda accuracy (alpha = 0.2, lambda = 0.5): 1 when plan_rul "
       "at the first replan at or after t_lambda = t_first + lambda (t_eol - t_first) is within "
       "+-alpha rul_true, else 0; NaN otherwise", share=True),
    _m("rul_horizon", "prognostic horizon", "s", "higher", "{:.1f}",
       "end_of_life: ProgPy's prognostic horizon, t_eol - t of the first replan whose plan_rul "
       "is within +-alpha rul_true (alpha = 0.2); NaN when none is or otherwise"),
    _m("map_draws", "map draws", "", None, "{:.0f}",
       "draws a random map took to connect start and goal"),
    _m("wall_time_s", "wall time", "s", "lower", "{:.3f}", "wall time of the mission"),
    # a campaign's summary and its report
    _m("success_rate", "success rate (goal reached)", "fraction", "higher", "{:.3f}",
       "goal_reached / runs"),
    _m("damage_optimum", "full-knowledge damage optimum", "", "lower", "{:.4g}",
       "the damage of the full-knowledge optimum on the run's true map ([report] optimum)"),
    _m("damage_ratio", "damage / full-knowledge optimum", "", "lower", "{:.3f}",
       "damage / damage_optimum: 1 is optimal ([report] optimum)"),
)}

#: The summary.json columns that are :data:`BUILTIN` metrics (a mission's, not a campaign's).
MISSION_METRICS = tuple(BUILTIN)[:tuple(BUILTIN).index("wall_time_s") + 1]


@hookimpl
def missionsim_register_metrics(register: Callable[..., None]) -> None:
    """The built-in metrics, registered as a plugin registers its own."""
    for m in BUILTIN.values():
        register(m.name, label=m.label, unit=m.unit, direction=m.direction, format=m.format,
                 doc=m.doc, share=m.share, table=m.table)
