"""Step 4 of a replan: the feasible (s', v) pairs compete on the cost J, and one wins.

T, D, P are min-max normalised and J is the cost function's weighted sum; ties go to the plan
with the least total weighted edge cost (the field's own numbers), then to the earlier speed,
then to the lower node index.  When no pair is feasible, ``planner.when_infeasible`` decides
(see :mod:`missionsim.planning.step`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

#: Relative tolerance under which two costs J count as tied.
TIE = 1e-9
#: What a replan did (plans.parquet ``mode``): some pair was feasible; or none was, and the
#: ``planner.when_infeasible`` rule chose.
MODES = ("feasible", "accomplish", "survive", "least_cost")


class Choice(NamedTuple):
    """The winner of a replan: ``win`` indexes the scored pairs, ``first`` the competing ones
    (whose costs are ``J``); ``n_feasible`` pairs were feasible; ``mode`` is one of
    :data:`MODES`."""

    win: int
    first: int
    J: np.ndarray
    n_feasible: int
    mode: str


def first_least(keys: list[tuple[np.ndarray, bool]]) -> int:
    """The first index that is least by ``keys[0]``, ties (within :data:`TIE`) broken by the
    next keys in turn, then by position.  Each key is (values, absolute): an absolute key counts
    values within TIE * max(1, |min|) as tied, a relative one within TIE * |min|."""
    values, absolute = keys[0]
    best = int(np.argmin(values))
    lo = float(values[best])
    tied = values <= lo + TIE * (max(1.0, abs(lo)) if absolute else abs(lo))
    if np.count_nonzero(tied) == 1:  # the common case: one winner
        return best
    rows = np.flatnonzero(tied)
    for values, absolute in keys[1:]:
        if rows.size == 1:
            break
        v = values[rows]
        lo = float(v.min())
        rows = rows[v <= lo + TIE * (max(1.0, abs(lo)) if absolute else abs(lo))]
    return int(rows[0])


def remaining_at_failure(T: np.ndarray, speeds: np.ndarray, pred: Any, phase: float,
                         dt: float) -> np.ndarray:
    """The plan length still to drive when the predicted alpha-quantile reaches the critical
    fault, max(0, length - v RUL) = v max(0, T - RUL), for each pair (0 when the RUL is
    censored at the plan's horizon: the plan is predicted to end first)."""
    rul = pred.rul_ticks * dt - phase
    return np.where(pred.censored, 0.0, speeds * np.maximum(T - np.maximum(rul, 0.0), 0.0))


def choose(T: np.ndarray, D: np.ndarray, W: np.ndarray, P: np.ndarray, feasible: np.ndarray,
           cost_fn: Any, when_infeasible: str, pred: Any, speeds: np.ndarray,
           scored: np.ndarray, n_nodes: int, phase: float, dt: float) -> Choice:
    """The winning pair among the scored ones (times T, terrains D, weighted edge costs W,
    prognosis terms P, ``feasible`` flags, the prognoser's prediction ``pred``).  ``scored``
    are the scored pairs' indices among all (speed-major over ``n_nodes`` candidates at
    ``speeds``), ``phase`` the time since the last health tick of length ``dt``."""
    n_feasible = int(np.count_nonzero(feasible))
    mode = "feasible" if n_feasible else when_infeasible
    if 0 < n_feasible < T.size:  # only the feasible pairs compete
        competing = np.flatnonzero(feasible)
        T_c, D_c, P_c, W_c = T[competing], D[competing], P[competing], W[competing]
    else:  # all compete: every pair is feasible, or none is
        competing = None
        T_c, D_c, P_c, W_c = T, D, P, W
    J = cost_fn.score(T_c, D_c, P_c)
    j_min = float(J.min())  # NaN when any J is
    if not math.isfinite(j_min):
        name = getattr(cost_fn, "name", type(cost_fn).__name__)
        raise ValueError(f"cost function {name!r} gave a non-finite cost J "
                         f"({j_min}) to the pairs of a replan")
    keys = [(J, True), (W_c, False)]  # J, then the plan's weighted edge cost
    if mode in ("accomplish", "survive"):  # the least predicted remaining length at failure
        pair_speeds = speeds[scored // n_nodes]
        keys.insert(0, (remaining_at_failure(T, pair_speeds, pred, phase, dt), True))
        if mode == "survive":  # before it, the least prognosis term: keep the most life
            keys.insert(0, (np.asarray(P, dtype=float), True))
    first = first_least(keys)
    win = first if competing is None else int(competing[first])
    return Choice(win, first, J, n_feasible, mode)
