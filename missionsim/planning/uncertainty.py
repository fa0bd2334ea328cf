"""How a plan's prediction treats the unseen cells it crosses: ``prognosis.unseen_terrain``
(docs/reference.md §2.5).

The planner profiles every plan s -> s' -> goal over the belief, where each unobserved cell has
the terrain estimator's point value, and the prognoser predicts the end-of-plan fault along that
one load profile.  That prediction has no spread from the map at all, while the fault is convex
in the terrain and the vehicle keeps choosing the easier cells it is about to see.  Three ways:

- ``belief`` (:class:`PointBelief`, the paper's): the prognoser's prediction as it is;
- ``sampled`` (:class:`SampledTerrain`): the unseen cells are drawn, independently, from the
  estimator's distribution of a free cell (:meth:`distribution
  <missionsim.world.estimators.FrequencyPosterior.distribution>`), ``prognosis.terrain_samples``
  maps a replan; every plan keeps its path and takes the drives of each drawn map, and the
  prediction is the mixture of the prognoser's predictions over the draws;
- ``conformal`` (:class:`ConformalCalibration`): split-conformal calibration of the point-value
  prediction.  Over missions simulated on maps drawn like the scenario's
  (:mod:`missionsim.kernel.conformal`), each replan gives the score
  ``(true end fault - m0) / (FVaR - m0)``, m0 the fault estimate at the replan; the scores are
  kept per bin of the mission's progress.  A plan's calibrated FVaR is then
  ``m0 + q (FVaR - m0)``, q the bin's conformal alpha-quantile, and its predictive
  distribution ``m0 + score (FVaR - m0)`` over the bin's scores.  On maps exchangeable with the
  calibration maps this covers with probability alpha by construction.  It is an increasing
  affine map of the FVaR within a replan, so J ranks the plans as before: only the feasibility
  rule and the RUL see the change.

The RUL of a mixture or a calibrated prediction is the first tick at which its alpha-quantile
reaches the critical fault, found by bisection over truncated predictions (:func:`first_crossing`;
the quantile grows with the ticks for a growing fault).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from missionsim.health.base import Prediction
from missionsim.health.particle import particle_statistics, sample_cvar
from missionsim.health.protocols import TerrainDistributionMember, implements
from missionsim.planning.fields.base import CostToGo
from missionsim.planning.profiles import FirstPieces
from missionsim.planning.rates import CellArrays, CellRates

#: the values of ``prognosis.unseen_terrain``
MODES = ("belief", "sampled", "conformal")
#: standard-normal quantile points per mixture component in a Gaussian mixture's ``samples``
MIXTURE_POINTS = 32


class Replan(NamedTuple):
    """What a replan's plans were made of, for a prediction that needs more than their drives:
    the strategy and its field ``dist``, the belief's ``cells``, the first ``pieces``, the
    ``targets`` s', the tick ``phase`` and ``partial`` drive, the indices of the ``scored``
    pairs (those whose s' reaches the goal), the vehicle's ``position``, the belief, and the
    fault estimate ``m0`` and its variance."""

    strategy: CostToGo
    dist: np.ndarray
    cells: CellArrays
    pieces: FirstPieces
    targets: np.ndarray
    phase: float
    partial: float
    scored: np.ndarray
    position: tuple[float, float]
    belief: Any
    m0: float


class PointBelief:
    """``belief``: the prognoser's prediction along the point-value belief, as it is."""

    name = "belief"

    def predict(self, prognoser: Any, drives: np.ndarray, n_ticks: np.ndarray,
                replan: Replan | None) -> Prediction:
        return prognoser.predict(drives, n_ticks)


def first_crossing(quantile_at: Callable[[np.ndarray, np.ndarray], np.ndarray],
                   end_quantile: np.ndarray, n_ticks: np.ndarray, critical: float) -> np.ndarray:
    """The first tick (1 .. n_ticks[k]) at which plan k's alpha-quantile reaches ``critical``,
    -1 where it does not by the plan's end (``end_quantile`` < critical).

    ``quantile_at(rows, ticks)`` is the alpha-quantile of plans ``rows`` after ``ticks`` of
    their ticks.  Bisection: the quantile is taken to grow with the ticks and to be below the
    critical fault now."""
    n_ticks = np.asarray(n_ticks, dtype=np.int64)
    rul = np.full(n_ticks.size, -1, dtype=np.int64)
    rows = np.flatnonzero(np.asarray(end_quantile) >= critical)
    lo = np.zeros(rows.size, dtype=np.int64)        # quantile(lo) < critical
    hi = n_ticks[rows].copy()                         # quantile(hi) >= critical
    while rows.size:
        open_ = hi - lo > 1
        if not open_.any():
            break
        sub = np.flatnonzero(open_)
        mid = (lo[sub] + hi[sub]) // 2
        reached = quantile_at(rows[sub], mid) >= critical
        hi[sub[reached]] = mid[reached]
        lo[sub[~reached]] = mid[~reached]
    rul[rows] = hi
    return rul


def _cut(drives: np.ndarray, rows: np.ndarray, ticks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first ``ticks`` ticks of plans ``rows``."""
    width = max(int(ticks.max(initial=1)), 1)
    return np.ascontiguousarray(drives[rows, :width]), ticks


class SampledTerrain:
    """``sampled``: the prediction is the mixture over ``samples`` draws of the unseen cells.

    Each draw gives every unobserved cell a terrain from the estimator's distribution of a free
    cell (the planner never believes an unknown cell to be an obstacle, and a plan would go
    around one); the plans keep their paths (the field of the point belief) and the first
    segment its drive (it lies in the swept window).  A prognoser that returns ``samples``
    (particles) gives the pooled samples, whose statistics are the particle prognoser's; a
    Gaussian one the mixture of its Gaussians, whose alpha-quantile is solved by bisection on
    the mixture's CDF."""

    name = "sampled"

    def __init__(self, samples: int, rng: np.random.Generator, rates: CellRates, risk: float,
                 critical: float) -> None:
        self.samples = int(samples)
        self.rng = rng
        self.rates = rates
        self.risk = float(risk)
        self.critical = float(critical)

    def draws(self, replan: Replan) -> list[np.ndarray]:
        """The drives (pairs scored, horizon) of the plans over each drawn map."""
        belief = replan.belief
        obstacle = float(belief.grid.obstacle)
        estimator = belief.estimator
        if not implements(estimator, TerrainDistributionMember):
            raise TypeError(f"prognosis.unseen_terrain = 'sampled' needs a terrain estimator "
                            f"with a distribution; {getattr(estimator, 'name', estimator)!r} "
                            "has none")
        dist = estimator.distribution(belief.grid.terrain, belief.observed, obstacle).free(obstacle)
        unseen = np.flatnonzero(~belief.observed.reshape(-1))
        _, table = self.rates.rates(dist.values)  # (S, K) drive per unit length
        out = []
        cells = replan.cells
        for _ in range(self.samples):
            pick = self.rng.choice(dist.values.size, size=unseen.size, p=dist.probabilities)
            drive_rate = cells.drive_rate.copy()
            drive_rate[:, unseen] = table[:, pick]
            drawn = cells._replace(drive_rate=drive_rate)
            prof = replan.strategy.profiles(replan.dist, drawn, replan.pieces, replan.targets,
                                            replan.phase, replan.partial)
            out.append(prof.drives[replan.scored])
        return out

    def predict(self, prognoser: Any, drives: np.ndarray, n_ticks: np.ndarray,
                replan: Replan | None) -> Prediction:
        assert replan is not None
        maps = self.draws(replan)
        preds = [prognoser.predict(d, n_ticks) for d in maps]
        if all(p.samples is not None and p.rul_samples is not None for p in preds):
            f_end = np.concatenate([p.samples for p in preds], axis=1)
            first = np.concatenate([p.rul_samples for p in preds], axis=1)
            return particle_statistics(f_end, first, self.risk, self.critical)
        means = np.stack([p.mean for p in preds])
        sds = np.sqrt(np.maximum(np.stack([p.var for p in preds]), 0.0))
        fvar = mixture_quantile(means, sds, self.risk)

        def quantile_at(rows: np.ndarray, ticks: np.ndarray) -> np.ndarray:
            parts = [prognoser.predict(*_cut(d, rows, ticks)) for d in maps]
            return mixture_quantile(np.stack([p.mean for p in parts]),
                                    np.sqrt(np.maximum(np.stack([p.var for p in parts]), 0.0)),
                                    self.risk)

        rul = first_crossing(quantile_at, fvar, n_ticks, self.critical)
        return mixture_prediction(means, sds, fvar, rul, self.risk, self.critical)


def mixture_quantile(means: np.ndarray, sds: np.ndarray, risk: float, iterations: int = 60
                     ) -> np.ndarray:
    """The ``risk``-quantile of the equal-weight mixture of N(means[r], sds[r]^2), (R, n) ->
    (n,), by bisection between the smallest and the largest component quantile (where the
    mixture's CDF is at most and at least ``risk``)."""
    from scipy.special import ndtr, ndtri  # on demand: the sampled mode only

    z = float(ndtri(risk))
    q = means + z * sds
    lo, hi = q.min(axis=0), q.max(axis=0)
    safe = np.where(sds > 0, sds, 1.0)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        cdf = np.where(sds > 0, ndtr((mid[None, :] - means) / safe),
                       (mid[None, :] >= means).astype(float)).mean(axis=0)
        below = cdf < risk
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return hi


def mixture_prediction(means: np.ndarray, sds: np.ndarray, fvar: np.ndarray, rul: np.ndarray,
                       risk: float, critical: float) -> Prediction:
    """The :class:`Prediction` of equal-weight Gaussian mixtures (R, n): moments, the given
    quantile and RUL, the tail extras, and ``samples`` of :data:`MIXTURE_POINTS` quantile points
    per component (their empirical CDF is the mixture's to 1 / (2 MIXTURE_POINTS))."""
    from scipy.special import ndtr, ndtri  # on demand: the sampled mode only

    mean = means.mean(axis=0)
    var = (sds * sds + means * means).mean(axis=0) - mean * mean
    mix_z = ndtri((np.arange(MIXTURE_POINTS) + 0.5) / MIXTURE_POINTS)
    points = (means[:, :, None] + sds[:, :, None] * mix_z[None, None, :])  # (R, n, P)
    samples = np.ascontiguousarray(points.transpose(1, 0, 2).reshape(means.shape[1], -1))
    safe = np.where(sds > 0, sds, 1.0)
    below = np.where(sds > 0, ndtr((critical - means) / safe),
                     (means < critical).astype(float)).mean(axis=0)
    cvar = sample_cvar(samples, fvar, risk)
    return Prediction(mean=mean, var=np.maximum(var, 0.0), fvar=fvar, rul_ticks=rul, cvar=cvar,
                      exceed=1.0 - below, censored_fraction=below, samples=samples)


class CalibrationTable(NamedTuple):
    """Conformal scores per progress bin: ``edges`` (B + 1,) of the mission's progress
    1 - |s - goal| / |start - goal|, and for each bin the sorted scores (true end fault - m0)
    / (FVaR - m0) of the calibration replans in it (pooled with the nearest bins until there
    are ``min_scores``); ``missions`` the calibration missions that reached the goal."""

    edges: np.ndarray
    scores: tuple[np.ndarray, ...]
    missions: int

    def bin_of(self, progress: float) -> int:
        b = int(np.searchsorted(self.edges, progress, side="right")) - 1
        return min(max(b, 0), len(self.scores) - 1)


def conformal_quantile(sorted_scores: np.ndarray, risk: float) -> float:
    """Split conformal: the ceil((n + 1) alpha)-th smallest of n scores (the largest when that
    exceeds n)."""
    n = sorted_scores.size
    k = min(math.ceil((n + 1) * risk - 1e-9), n)
    return float(sorted_scores[k - 1])


def progress_of(position: tuple[float, float], start: tuple[int, int], goal: tuple[int, int]
                ) -> float:
    """1 - |s - goal| / |start - goal|, within [0, 1]."""
    total = math.dist(start, goal)
    return min(max(1.0 - math.dist(position, goal) / total, 0.0), 1.0) if total > 0 else 1.0


class ConformalCalibration:
    """``conformal``: the prognoser's point-value prediction, calibrated (module docstring)."""

    name = "conformal"

    def __init__(self, table: CalibrationTable, start: tuple[int, int], goal: tuple[int, int],
                 risk: float, critical: float) -> None:
        self.table = table
        self.start, self.goal = start, goal
        self.risk = float(risk)
        self.critical = float(critical)
        self._q = tuple(conformal_quantile(s, self.risk) for s in table.scores)

    def predict(self, prognoser: Any, drives: np.ndarray, n_ticks: np.ndarray,
                replan: Replan | None) -> Prediction:
        assert replan is not None
        base = prognoser.predict(drives, n_ticks)
        b = self.table.bin_of(progress_of(replan.position, self.start, self.goal))
        scores, q, m0 = self.table.scores[b], self._q[b], replan.m0
        scale = np.maximum(base.fvar - m0, 0.0)
        fvar = m0 + q * scale
        samples = m0 + scale[:, None] * scores[None, :]

        def quantile_at(rows: np.ndarray, ticks: np.ndarray) -> np.ndarray:
            part = prognoser.predict(*_cut(drives, rows, ticks))
            return m0 + q * np.maximum(part.fvar - m0, 0.0)

        rul = first_crossing(quantile_at, fvar, n_ticks, self.critical)
        exceed = (samples >= self.critical).mean(axis=1)
        cvar = sample_cvar(samples, fvar, self.risk)
        return Prediction(mean=m0 + scale * float(scores.mean()),
                          var=scale * scale * float(scores.var()), fvar=fvar, rul_ticks=rul,
                          cvar=cvar, exceed=exceed, censored_fraction=1.0 - exceed,
                          samples=samples)
