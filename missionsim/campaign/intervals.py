"""95% intervals by the unit of replication: the runs of a campaign that share a map are one
cluster.  Every interval the summary, the terminal table, the report and the comparisons show
comes from here.

The map decides most of a mission, so runs on the same map are not independent.  Where a
group's runs lie on G ≥ 2 maps:

* a mean is the pooled mean over the N runs, x̄ = Σx / N (a ratio estimator when maps carry
  unequal numbers of runs), with the cluster-robust variance G/(G−1) · Σ_g e_g² / N², e_g the
  sum of the residuals x − x̄ of the runs on map g, and Student's t with G − 1 degrees of
  freedom.  With equal runs per map this is exactly the t interval over the per-map means; with
  one run per map, the plain t interval over the runs.
* a proportion has Wilson's score interval at the effective sample size (Korn and Graubard,
  1998): n_eff = N / deff · (t(N−1) / t(G−1))², deff the same cluster-robust variance of p̂
  over the one that treats every run as its own cluster, p̂(1 − p̂)/(N − 1), and at least 1
  (1 when p̂ is 0 or 1: no spread between maps to measure).  The interval never collapses to
  a point: with no success its upper bound is z² / (n_eff + z²) > 0.

Runs that all lie on one map (a scenario's fixed map, ``maps = 1``) have no map-to-map spread
to measure: their intervals are the plain per-run ones (t over the runs, Wilson over N) and
speak of that map only.  docs/design.md, *Intervals by the unit of replication*, says why.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pandas as pd
from scipy.special import stdtrit

Z95 = 1.959963984540054  # the 97.5% point of N(0, 1)

#: Columns that say which map a run drove on: every scenario key of the ``[map]`` section.
MAP_PREFIX = "map."


class MeanCI(NamedTuple):
    """The finite values' count, mean, standard deviation (n−1) and 95% interval."""

    n: int
    mean: float
    sd: float
    low: float
    high: float


def t975(df: float) -> float:
    """The 97.5% point of Student's t with ``df`` degrees of freedom."""
    return float(stdtrit(df, 0.975))


def _cluster_sums(residuals: np.ndarray, units: np.ndarray | None) -> np.ndarray:
    """The residuals summed per unit (each value its own unit without ``units``)."""
    if units is None:
        return residuals
    _, inverse = np.unique(units, return_inverse=True)
    return np.bincount(inverse.ravel(), weights=residuals)


def _cluster_variance(residuals: np.ndarray, units: np.ndarray | None) -> tuple[float, int]:
    """The cluster-robust variance of a mean, G/(G−1) Σ e_g² / N², and G."""
    sums = _cluster_sums(residuals, units)
    g, n = sums.size, residuals.size
    if g < 2:
        return math.nan, g
    return g / (g - 1) * float(np.dot(sums, sums)) / (n * n), g


def mean_ci(values: np.ndarray, units: np.ndarray | None = None) -> MeanCI:
    """n, mean, standard deviation (n−1) and the 95% interval of the finite values, with the
    map ``units`` (one label per value) as clusters, or every value its own unit."""
    x = np.asarray(values, dtype=float)
    keep = np.isfinite(x)
    x = x[keep]
    u = None if units is None else np.asarray(units)[keep]
    n = x.size
    if n == 0:
        return MeanCI(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if n < 2:
        return MeanCI(n, mean, math.nan, math.nan, math.nan)
    sd = float(x.std(ddof=1))
    var, g = _cluster_variance(x - mean, u)
    if g < 2:
        return MeanCI(n, mean, sd, math.nan, math.nan)
    half = t975(g - 1) * math.sqrt(var)
    return MeanCI(n, mean, sd, mean - half, mean + half)


def wilson(successes: float, n: float) -> tuple[float, float]:
    """Wilson's 95% score interval of ``successes`` out of ``n`` (n may be an effective,
    non-integer size)."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1 + Z95 ** 2 / n
    centre = (p + Z95 ** 2 / (2 * n)) / denom
    half = Z95 * math.sqrt(max(p * (1 - p), 0.0) / n + Z95 ** 2 / (4 * n * n)) / denom
    low = 0.0 if p <= 0 else max(0.0, centre - half)
    high = 1.0 if p >= 1 else min(1.0, centre + half)
    return low, high


def effective_size(hits: np.ndarray, units: np.ndarray) -> float:
    """Korn and Graubard's effective sample size of the proportion of ``hits`` when the
    ``units`` are clusters: N / deff · (t(N−1) / t(G−1))², deff ≥ 1; NaN for G < 2."""
    h = np.asarray(hits, dtype=float)
    n = h.size
    p = float(h.mean()) if n else math.nan
    var, g = _cluster_variance(h - p, np.asarray(units)) if n else (math.nan, 0)
    if g < 2:
        return math.nan
    srs = p * (1 - p) / (n - 1)  # the same estimator with every run its own cluster
    deff = max(1.0, var / srs) if srs > 0 else 1.0
    return n / deff * (t975(n - 1) / t975(g - 1)) ** 2


def proportion_ci(hits: np.ndarray, units: np.ndarray | None = None) -> tuple[float, float]:
    """The 95% interval of the proportion of true ``hits``: Wilson's over the runs, or with the
    map ``units`` as clusters, Wilson's at the effective size (:func:`effective_size`)."""
    h = np.asarray(hits, dtype=bool)
    if units is None:
        return wilson(int(h.sum()), h.size)
    n_eff = effective_size(h, np.asarray(units))
    if not math.isfinite(n_eff):
        return math.nan, math.nan
    return wilson(float(h.mean()) * n_eff, n_eff)


def map_units(runs: pd.DataFrame) -> np.ndarray | None:
    """The map of each run as an integer label: runs with equal values in every ``map.*`` column
    (with ``maps``, ``map.seed``) drove the same map.  None when the runs lie on fewer than two
    maps: no column, or one value (every run on the scenario's fixed map)."""
    columns = [c for c in runs.columns if str(c).startswith(MAP_PREFIX)]
    if not columns or runs.empty:
        return None
    labels = runs.groupby(columns, sort=False, dropna=False).ngroup().to_numpy()
    return labels if np.unique(labels).size > 1 else None


def count_units(units: np.ndarray | None) -> int:
    """The number of maps ``units`` names (1: one map)."""
    return 1 if units is None else int(np.unique(units).size)


def unit_text(runs: int, maps: int) -> str:
    """What a group's runs are, e.g. ``50 maps × 4 seeds`` or ``1 map × 20 seeds``."""
    if maps <= 1:
        return f"1 map × {runs} seed{'s' * (runs != 1)}"
    if runs % maps == 0:
        seeds = runs // maps
        return f"{maps} maps × {seeds} seed{'s' * (seeds != 1)}"
    return f"{runs} runs on {maps} maps"
