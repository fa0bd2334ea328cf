"""How right the prognosis was: the calibration of a mission's predictions against its truth.

At every replan the planner keeps the prediction of the plan it chose: the fault at the end of
that plan (the goal), and its RUL.  Once the mission has ended the truth is known, and each
replan gets (docs/reference.md, plans.parquet; docs/design.md, "Calibration"):

- ``pit``: the probability integral transform of the true end-of-mission fault under the
  predicted distribution, F(truth).  For a prognoser that gives equally weighted draws
  (``Prediction.samples``, the particle prognoser's end-of-plan particles) it is the share of
  draws at or below the truth; else the Gaussian Phi((truth - mean) / sd) of the predicted mean
  and variance (the EKF, the UKF plugin, any other).  A calibrated prognosis gives PITs uniform
  on [0, 1];
- ``covered``: 1.0 when the truth is at or below the row's FVaR_alpha (``plan_fvar``), 0.0
  when above: a calibrated FVaR_alpha covers a fraction alpha of the replans;
- ``rul_true``: the true time to failure from the replan (end_of_life missions), beside the
  predicted ``plan_rul``; and ``rul_covered``, 1.0 when the truth is at or after ``plan_rul``.

The truth at the goal exists only when the mission reached it.  After an end of life the fault
is at the critical value before the goal, so the FVaR of a plan that promised to stay below the
critical fault is known not to have covered it (``covered`` 0.0); the rest is NaN.  Each mission
then gets the summary entries of :func:`mission_calibration`: the coverage of its replans, the
PIT and the covered flag at the first, middle and last replan, the sharpness at the first, and
(end_of_life only) the alpha-lambda accuracy and the prognostic horizon of its RUL as NASA
ProgPy's metrics define them (:func:`alpha_lambda`, :func:`prognostic_horizon`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: The alpha of the RUL's alpha-lambda accuracy and prognostic horizon: a prediction is within
#: bounds when its RUL is within +-alpha of the true RUL (ProgPy's alpha, not prognosis.risk).
RUL_ALPHA = 0.2
#: The lambda of the alpha-lambda accuracy: its prediction time, as a fraction of the way from
#: the first replan to the end of life, t_lambda = t_first + lambda (t_eol - t_first).
RUL_LAMBDA = 0.5

#: The per-mission entries of summary.json (and columns of runs.parquet), in order.
SUMMARY_KEYS = ("coverage", "pit_first", "pit_mid", "pit_last", "covered_first",
                "covered_mid", "covered_last", "sharpness_first", "rul_coverage",
                "rul_alpha_lambda", "rul_horizon")

NAN = math.nan


_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_PHI = np.frompyfunc(lambda z: 0.5 * math.erfc(-z * _INV_SQRT2), 1, 1)


def normal_cdf(z: Any) -> np.ndarray:
    """Phi(z) elementwise, 0.5 erfc(-z / sqrt 2) by :func:`math.erfc`: within 1e-16 absolute
    of :func:`scipy.special.ndtr` (tests compare), without importing scipy.special, for the
    few numbers of a mission's calibration."""
    return np.asarray(_PHI(np.asarray(z, dtype=float)), dtype=float)


def pit(truth: float, mean: Any, var: Any, samples: np.ndarray | None = None) -> Any:
    """The probability integral transform F(truth) of predicted end-of-plan faults.

    With ``samples`` (equally weighted draws, one prediction's (S,) or one row per prediction):
    the share of draws <= truth.  Without: the Gaussian Phi((truth - mean) / sqrt(var)) of each
    ``mean`` and ``var`` (scalars or arrays), a step at the mean where var is 0.  NaN when the
    truth is NaN.  A float for one prediction, else an array."""
    if not math.isfinite(truth):
        out = np.full(np.shape(mean) if samples is None else np.shape(samples)[:-1], NAN)
    elif samples is not None:
        draws = np.asarray(samples)
        out = np.count_nonzero(draws <= truth, axis=-1) / draws.shape[-1]
    else:
        mean = np.asarray(mean, dtype=float)
        sd = np.sqrt(np.maximum(np.asarray(var, dtype=float), 0.0))
        spread = sd > 0.0
        if spread.all():
            out = normal_cdf((truth - mean) / sd)
        else:  # a point prediction: a step at its mean
            z = (truth - mean) / np.where(spread, sd, 1.0)
            out = np.where(spread, normal_cdf(z), np.where(truth >= mean, 1.0, 0.0))
    return float(out) if np.ndim(out) == 0 else out


#: The calibration fields of a plans.parquet row, in order (NaN where the truth is unknown).
REPLAN_FIELDS = ("pit", "covered", "rul_true", "rul_covered")


def replan_calibration(plans: Mapping[str, np.ndarray], samples: Sequence[np.ndarray | None],
                       outcome: str, truth: float, end_time: float, critical: float
                       ) -> dict[str, np.ndarray]:
    """The calibration of every replan of a mission that ended with ``outcome`` at
    ``end_time``, its true fault then ``truth``: one array per :data:`REPLAN_FIELDS`.

    ``plans`` holds the columns ``t``, ``plan_fvar``, ``plan_fault_mean``, ``plan_fault_var``
    and ``plan_rul``; ``samples[i]`` is the chosen plan's draws of replan i, or None (Gaussian).
    goal_reached: the PIT and covered (the true RUL is only known to be past the end).
    end_of_life: ``rul_true`` and ``rul_covered``; ``covered`` 0.0 where the plan's FVaR was
    below ``critical``, else NaN; the PIT unknown.  Any other outcome: all NaN."""
    t = np.asarray(plans["t"], dtype=float)
    fvar = np.asarray(plans["plan_fvar"], dtype=float)
    out = {name: np.full(t.size, NAN) for name in REPLAN_FIELDS}
    if outcome == "goal_reached":
        p = pit(truth, plans["plan_fault_mean"], plans["plan_fault_var"])
        out["pit"] = np.atleast_1d(p).astype(float)
        for i, draws in enumerate(samples):
            if draws is not None:
                out["pit"][i] = pit(truth, NAN, NAN, draws)
        out["covered"] = np.where(truth <= fvar, 1.0, 0.0)
    elif outcome == "end_of_life":
        rul = end_time - t
        out["covered"] = np.where(fvar < critical, 0.0, NAN)
        out["rul_true"] = rul
        out["rul_covered"] = np.where(rul >= np.asarray(plans["plan_rul"], dtype=float), 1.0,
                                      0.0)
    return out


def alpha_lambda(t: np.ndarray, rul: np.ndarray, censored: np.ndarray, rul_true: np.ndarray,
                 alpha: float = RUL_ALPHA, lam: float = RUL_LAMBDA) -> float:
    """ProgPy's alpha-lambda accuracy of a mission's RUL predictions: 1.0 when the prediction at
    the first replan at or after t_lambda = t[0] + lam (t_eol - t[0]) is within alpha of the
    truth, |rul - rul_true| <= alpha rul_true, else 0.0; NaN without a true RUL or a replan
    after t_lambda.

    ``t`` are the replan times, ``rul`` the predicted RULs (``plan_rul``), ``rul_true`` the true
    ones, t_eol = t + rul_true.  A censored prediction (the RUL is beyond the plan's horizon,
    ``plan_rul`` a lower bound) places no mass inside the bounds: never within.  ProgPy's
    bounds on the time of event, gt -+ alpha (gt - t), are these bounds on the RUL; with one
    point prediction per replan its share in bounds is 0 or 1, so any beta in (0, 1] agrees."""
    t, rul, rul_true = (np.asarray(a, dtype=float) for a in (t, rul, rul_true))
    censored = np.asarray(censored, dtype=bool)
    if t.size == 0 or not np.isfinite(rul_true[0]):
        return NAN
    eol = t[0] + rul_true[0]
    at = np.flatnonzero(t >= t[0] + lam * (eol - t[0]))
    if at.size == 0:
        return NAN
    i = at[0]
    return 1.0 if _within(rul[i], censored[i], rul_true[i], alpha) else 0.0


def prognostic_horizon(t: np.ndarray, rul: np.ndarray, censored: np.ndarray,
                       rul_true: np.ndarray, alpha: float = RUL_ALPHA) -> float:
    """ProgPy's prognostic horizon of a mission's RUL predictions: t_eol - t_i for the first
    replan i whose prediction is within alpha of the true RUL (as in :func:`alpha_lambda`) with
    t_eol - t_i > 0; NaN when none is (ProgPy's None) or there is no true RUL."""
    t, rul, rul_true = (np.asarray(a, dtype=float) for a in (t, rul, rul_true))
    censored = np.asarray(censored, dtype=bool)
    for i in range(t.size):
        if not np.isfinite(rul_true[i]):
            return NAN
        if rul_true[i] > 0 and _within(rul[i], censored[i], rul_true[i], alpha):
            return float(rul_true[i])
    return NAN


def _within(rul: float, censored: bool, rul_true: float, alpha: float) -> bool:
    return (not censored) and abs(rul - rul_true) <= alpha * rul_true


def mission_calibration(plans: Any, truth: float, outcome: str) -> dict[str, float]:
    """The calibration entries of a mission's summary (:data:`SUMMARY_KEYS`) from its plans:
    a DataFrame, or a mapping of its columns (with the calibration fields).

    coverage: the share of covered replans among those where it is known; ``*_first``,
    ``*_mid``, ``*_last``: replan 0, n // 2 and n - 1; sharpness_first: the first FVaR over
    the true end fault (goal_reached and a positive truth, else NaN); rul_coverage: the share
    of replans whose true RUL was at or after the predicted one; rul_alpha_lambda and
    rul_horizon: :func:`alpha_lambda` and :func:`prognostic_horizon` (end_of_life only)."""
    def column(name: str) -> np.ndarray:
        return np.asarray(plans[name])

    n = len(column("t"))
    out = dict.fromkeys(SUMMARY_KEYS, NAN)
    if n == 0:
        return out
    p, covered = column("pit").astype(float), column("covered").astype(float)
    out["coverage"] = _share(covered)
    for where, i in (("first", 0), ("mid", n // 2), ("last", n - 1)):
        out[f"pit_{where}"] = float(p[i])
        out[f"covered_{where}"] = float(covered[i])
    fvar0 = float(column("plan_fvar")[0])
    if outcome == "goal_reached" and truth > 0:
        out["sharpness_first"] = fvar0 / truth
    rul_true = column("rul_true").astype(float)
    if outcome == "end_of_life":
        t, rul = column("t").astype(float), column("plan_rul").astype(float)
        censored = column("plan_rul_censored").astype(bool)
        out["rul_coverage"] = _share(column("rul_covered").astype(float))
        out["rul_alpha_lambda"] = alpha_lambda(t, rul, censored, rul_true)
        out["rul_horizon"] = prognostic_horizon(t, rul, censored, rul_true)
    # every unknown is the one math.nan, so that two summaries of the same mission compare
    # equal (dict equality tries identity first; nan != nan)
    return {k: v if v == v else NAN for k, v in out.items()}


def _share(flags: np.ndarray) -> float:
    """The mean of the finite 0/1 flags; NaN when none is."""
    known = flags[np.isfinite(flags)]
    return float(known.mean()) if known.size else NAN
