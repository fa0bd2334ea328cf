"""The records a mission keeps: the legs the vehicle drives, one step row per health tick and
one plan row per replan, as named tuples.

Each record's fields are its columns, in order: ``STEP_COLUMNS`` and ``PLAN_COLUMNS`` (the
columns of steps.parquet and plans.parquet, docs/reference.md, Output files) and
``LEG_COLUMNS`` are their ``_fields``, and an observer's :class:`Tick` is a step row with the
tick's number first and its drive after its load.  Named tuples cost what plain tuples do: the
kernel builds one per leg, tick and replan and reads them by name.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

# what observers receive is part of the contract (missionsim.contracts), named here too
from missionsim.contracts import Replan, StepRow, Tick, tick_of

__all__ = ["LEG_COLUMNS", "PLAN_COLUMNS", "STEP_COLUMNS", "Leg", "PlanRow", "Replan", "StepRow",
           "Tick", "new_leg", "new_step_row", "tick_of"]


class Leg(NamedTuple):
    """One straight piece the vehicle drives over one terrain cell, at one speed."""

    t0: float  # start time [s]
    t1: float  # end time [s]
    x0: float
    y0: float
    x1: float
    y1: float
    speed: float
    terrain: float
    load: float  # the load it applies
    drive: float  # the damage drive of the piece (additive over pieces)


class PlanRow(NamedTuple):
    """One replan: a row of plans.parquet, from the planner's decision."""

    t: float
    x: float
    y: float
    target_x: float
    target_y: float
    exec_x: float
    exec_y: float
    speed: float
    candidates: int
    feasible: int
    cost: float
    plan_time: float
    plan_terrain: float
    plan_fvar: float
    plan_fault_mean: float
    plan_fault_var: float
    plan_rul: float
    plan_rul_censored: bool
    plan_rul_censored_fraction: float
    mode: str
    estimate_mean: float
    # filled in once the mission has ended (missionsim.health.calibration); NaN until then
    pit: float = math.nan  # where the true end fault fell in the predicted distribution
    covered: float = math.nan  # 1.0 when the true end fault <= plan_fvar, 0.0 when above
    rul_true: float = math.nan  # the true time to failure from the replan [s]
    rul_covered: float = math.nan  # 1.0 when rul_true >= plan_rul, 0.0 when before

    @classmethod
    def of(cls, t: float, position: tuple[float, float], decision: Any) -> PlanRow:
        """The row of a decision (:class:`missionsim.planning.step.Decision`) taken at time
        ``t`` at ``position``."""
        d = decision
        return tuple.__new__(cls, (  # the fields in order (tests/test_kernel_bookkeeping.py)
            t, position[0], position[1], d.target[0], d.target[1], d.execute_to[0],
            d.execute_to[1], d.speed, d.candidates, d.feasible, d.cost, d.plan_time,
            d.plan_terrain, d.plan_fvar, d.plan_fault_mean, d.plan_fault_var, d.plan_rul,
            d.plan_rul_censored, d.plan_rul_censored_fraction, d.mode, d.estimate_mean,
            *_UNKNOWN))

    def calibrated(self, fields: tuple[float, float, float, float]) -> PlanRow:
        """The row with its calibration fields (pit, covered, rul_true, rul_covered)."""
        return _new_plan_row(self[:_CALIBRATION_AT] + fields)


_UNKNOWN = (math.nan,) * 4
_CALIBRATION_AT = PlanRow._fields.index("pit")

#: Fast constructors from one tuple of all fields in order (``tuple.__new__``: no Python
#: frame), for the rows made every health tick and every piece of a leg; the records are the
#: same as ``StepRow(...)`` and ``Leg(...)`` make.
new_step_row = functools.partial(tuple.__new__, StepRow)
new_leg = functools.partial(tuple.__new__, Leg)
_new_plan_row = functools.partial(tuple.__new__, PlanRow)

LEG_COLUMNS: list[str] = list(Leg._fields)
STEP_COLUMNS: list[str] = list(StepRow._fields)
PLAN_COLUMNS: list[str] = list(PlanRow._fields)
