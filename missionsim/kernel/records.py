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
from typing import Any, NamedTuple, get_type_hints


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


class StepRow(NamedTuple):
    """One health tick: a row of steps.parquet."""

    t: float
    x: float
    y: float
    speed: float
    terrain: float
    load: float  # the load averaged over the tick
    fault_true: float
    measurement: float
    fault_mean: float
    fault_var: float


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
            d.plan_rul_censored, d.plan_rul_censored_fraction, d.mode, *_UNKNOWN))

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

#: where a tick's ``drive`` goes among the step row's fields: after the ``load``
_DRIVE_AT = StepRow._fields.index("load") + 1
_STEP_TYPES = list(get_type_hints(StepRow).items())

#: One health tick, as an observer sees it (``missionsim_tick``): ``number`` (ticks since the
#: start; 0 is the measurement at t = 0), the fields of its :class:`StepRow`, and after ``load``
#: the tick's ``drive``.
Tick: Any = NamedTuple("Tick", [("number", int), *_STEP_TYPES[:_DRIVE_AT],  # type: ignore[misc]
                                ("drive", float), *_STEP_TYPES[_DRIVE_AT:]])
Tick.__doc__ = ("One health tick, as an observer sees it: its number, the steps.parquet row "
                "and, after the load, the tick's drive.")
Tick.__module__ = __name__


def tick_of(number: int, row: StepRow, drive: float) -> Any:
    """The :class:`Tick` of tick ``number`` with step row ``row`` and drive ``drive``."""
    return Tick._make((number, *row[:_DRIVE_AT], drive, *row[_DRIVE_AT:]))


class Replan(NamedTuple):
    """One replan, as an observer sees it: its plans.parquet row number, time, position, decision."""

    number: int  # its row in plans.parquet
    t: float
    position: tuple[float, float]
    decision: Any
