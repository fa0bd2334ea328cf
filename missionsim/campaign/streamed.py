"""The summary of a campaign from one pass over its runs, in memory that does not grow with them.

:class:`Aggregates` takes the runs table a batch at a time (:func:`store.runs_batches`) and keeps
per group (the manifest's ``group_keys``) and per map of the group:

* the runs, ok runs, failed runs and successes (goal reached and ok);
* per metric the count of finite values of the ok runs, their mean and sum of squared
  deviations (Chan, Golub and LeVeque's pairwise merge of batch moments: no cancellation), and
  for a 0/1 metric (``share``) the count above 0.5;

and per group, for the metrics the figures draw, a :class:`~missionsim.campaign.sketch.
QuantileSketch` of the ok runs' values and a sample of at most :data:`SAMPLE` ok runs (those
with the smallest hash of their run index: the same sample whatever the batches, a seeded
bottom-k sample).

The intervals of :func:`missionsim.campaign.summary.summarize` are functions of these sums
(:mod:`missionsim.campaign.intervals`): the pooled mean is Σ n_g m_g / Σ n_g, the residual sum
of map g is e_g = n_g (m_g − x̄), the proportion's the successes less n_g p̂; so the streamed
summary (:meth:`Aggregates.summary`) is the in-memory one, up to rounding.  Memory grows with
the groups × maps × metrics (the design), the sketches with log(runs), not with the runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from missionsim import plugins
from missionsim.campaign.intervals import MAP_PREFIX, t975, wilson
from missionsim.campaign.sketch import QuantileSketch
from missionsim.campaign.summary import metric_columns

#: Runs per group kept as a sample (the dots of the distribution figures).
SAMPLE = 2000
_SALT = np.uint64(0x5EED_0F_5A3B1E)


def run_keys(runs: np.ndarray) -> np.ndarray:
    """A pseudo-random 64-bit key per run index (splitmix64 of the index, salted): a run's
    place in the bottom-k sample, independent of the order the runs are read in."""
    with np.errstate(over="ignore"):
        z = np.asarray(runs, dtype=np.uint64) + _SALT
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def _canonical(value) -> object:
    """A group or map value as a dictionary key (every NaN one key, as groupby(dropna=False))."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ("nan",)
    if isinstance(value, np.floating) and np.isnan(value):
        return ("nan",)
    return value.item() if hasattr(value, "item") else value


def _equals(column: pd.Series, text: str) -> np.ndarray:
    """Where a text column is ``text`` (compared in its own type: no Python str per row)."""
    return (column == text).to_numpy(dtype=bool, na_value=False)


@dataclass
class _Moments:
    """Per (group, map) pair and metric: the finite values' count, mean, sum of squared
    deviations and count above 0.5; grown as pairs appear."""

    count: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    mean: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    m2: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    above: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def grow(self, pairs: int, metrics: int) -> None:
        if self.count.shape == (pairs, metrics):
            return
        for name in ("count", "mean", "m2", "above"):
            old = getattr(self, name)
            new = np.zeros((pairs, metrics))
            new[: old.shape[0], : old.shape[1]] = old
            setattr(self, name, new)

    def add(self, j: int, pair: np.ndarray, x: np.ndarray, pairs: int) -> None:
        """Merge the values ``x`` of metric ``j`` at their ``pair``s (Chan's update)."""
        nb = np.bincount(pair, minlength=pairs).astype(float)
        sb = np.bincount(pair, weights=x, minlength=pairs)
        has = nb > 0
        mb = np.where(has, sb / np.maximum(nb, 1), 0.0)
        m2b = np.bincount(pair, weights=(x - mb[pair]) ** 2, minlength=pairs)
        na, ma = self.count[:, j], self.mean[:, j]
        n = na + nb
        delta = mb - ma
        safe = np.maximum(n, 1)
        self.mean[:, j] = np.where(has, ma + delta * nb / safe, ma)
        self.m2[:, j] += np.where(has, m2b + delta ** 2 * na * nb / safe, 0.0)
        self.count[:, j] = n
        self.above[:, j] += np.bincount(pair, weights=(x > 0.5).astype(float), minlength=pairs)


class Aggregates:
    """The moments, counts, sketches and samples of a runs table, fed a batch at a time."""

    def __init__(self, group_keys: Sequence[str], exclude: Sequence[str] = (),
                 sketched: Sequence[str] = (), sample: int = SAMPLE, seed: int = 0) -> None:
        self.group_keys = list(group_keys)
        self.exclude = list(exclude)
        self.sketched = list(sketched)
        self.sample_size = sample
        self.seed = seed
        self.metrics: list[str] | None = None
        self.columns: list[str] = []
        self.groups: dict[object, int] = {}
        self.first_rows: list[dict] = []  # the first run of each group: its key values, case
        self.maps: dict[object, int] = {}
        self.pairs: dict[tuple[int, int], int] = {}
        self.pair_group = np.zeros(0, dtype=np.int64)
        self.pair_map = np.zeros(0, dtype=np.int64)
        self.has_map_columns = False
        self.runs = np.zeros(0)  # per pair
        self.ok = np.zeros(0)
        self.failed = np.zeros(0)
        self.hits = np.zeros(0)
        self.moments = _Moments()
        self.sketches: dict[tuple[int, str], QuantileSketch] = {}
        self.samples: list[dict[str, np.ndarray]] = []
        self.rows = 0

    # ---- one batch ---------------------------------------------------------------------------

    def _ids(self, frame: pd.DataFrame, keys: list[str], table: dict) -> np.ndarray:
        """Each row's global id of its values in ``keys`` (new ones numbered in order)."""
        if not keys:
            return np.zeros(len(frame), dtype=np.int64)
        local = frame.groupby(keys, sort=False, dropna=False).ngroup().to_numpy()
        _, first = np.unique(local, return_index=True)
        mapping = np.empty(len(first), dtype=np.int64)
        for code, row in enumerate(first):
            key = tuple(_canonical(frame[k].iloc[int(row)]) for k in keys)
            if key not in table:
                table[key] = len(table)
                if table is self.groups:
                    self.first_rows.append({k: frame[k].iloc[int(row)]
                                            for k in dict.fromkeys(["case", *self.group_keys])
                                            if k in frame})
            mapping[code] = table[key]
        return mapping[local]

    def update(self, frame: pd.DataFrame) -> None:
        """Add a batch of runs (rows of the runs table, in run order)."""
        if not len(frame):
            return
        if self.metrics is None:
            self.metrics = metric_columns(frame, [*self.group_keys, *self.exclude])
            self.columns = list(frame.columns)
            self.has_map_columns = any(str(c).startswith(MAP_PREFIX) for c in frame.columns)
        metrics = self.metrics
        self.rows += len(frame)
        group = self._ids(frame, self.group_keys, self.groups)
        maps = self._ids(frame, [c for c in frame.columns if str(c).startswith(MAP_PREFIX)],
                         self.maps)
        combined = group * (len(self.maps) + 1) + maps
        uniq, inverse = np.unique(combined, return_inverse=True)
        mapping = np.empty(len(uniq), dtype=np.int64)
        for i, c in enumerate(uniq):
            key = (int(c) // (len(self.maps) + 1), int(c) % (len(self.maps) + 1))
            if key not in self.pairs:
                self.pairs[key] = len(self.pairs)
                self.pair_group = np.r_[self.pair_group, key[0]]
                self.pair_map = np.r_[self.pair_map, key[1]]
            mapping[i] = self.pairs[key]
        pair = mapping[inverse.ravel()]
        p = len(self.pairs)
        for name in ("runs", "ok", "failed", "hits"):
            old = getattr(self, name)
            setattr(self, name, np.r_[old, np.zeros(p - old.size)])
        self.moments.grow(p, len(metrics))
        ok = _equals(frame["status"], "ok")
        hit = ok & _equals(frame["outcome"], "goal_reached") if "outcome" in frame \
            else np.zeros(len(frame), dtype=bool)
        self.runs += np.bincount(pair, minlength=p)
        self.ok += np.bincount(pair, weights=ok.astype(float), minlength=p)
        self.failed += np.bincount(pair, weights=_equals(frame["status"], "failed")
                                   .astype(float), minlength=p)
        self.hits += np.bincount(pair, weights=hit.astype(float), minlength=p)
        values = {}
        for j, m in enumerate(metrics):
            x = frame[m].to_numpy(dtype=float, na_value=np.nan) if m in frame else \
                np.full(len(frame), np.nan)
            values[m] = x
            keep = ok & np.isfinite(x)
            self.moments.add(j, pair[keep], x[keep], p)
        self._sketch_and_sample(frame, group, ok, values)

    def _sketch_and_sample(self, frame: pd.DataFrame, group: np.ndarray, ok: np.ndarray,
                           values: dict[str, np.ndarray]) -> None:
        shown = [m for m in self.sketched if m in values]
        run = frame["run"].to_numpy() if "run" in frame else np.arange(self.rows - len(frame),
                                                                       self.rows)
        while len(self.samples) < len(self.groups):
            self.samples.append({"key": np.zeros(0, np.uint64), "run": np.zeros(0, np.int64),
                                 **{m: np.zeros(0) for m in shown}})
        for g in np.unique(group[ok]):
            rows = ok & (group == g)
            for m in shown:
                sketch = self.sketches.get((int(g), m))
                if sketch is None:
                    seed = self.seed * 1_000_003 + int(g) * 101 + self.sketched.index(m)
                    sketch = self.sketches[(int(g), m)] = QuantileSketch(seed=seed)
                sketch.update(values[m][rows])
            kept = self.samples[g]
            merged = {"key": np.r_[kept["key"], run_keys(run[rows])],
                      "run": np.r_[kept["run"], run[rows]],
                      **{m: np.r_[kept[m], values[m][rows]] for m in shown}}
            if merged["key"].size > self.sample_size:
                smallest = np.argpartition(merged["key"], self.sample_size)[: self.sample_size]
                merged = {k: v[smallest] for k, v in merged.items()}
            self.samples[g] = merged

    # ---- results -----------------------------------------------------------------------------

    def group_pairs(self, g: int) -> np.ndarray:
        """The pairs (maps) of group ``g``."""
        return np.flatnonzero(self.pair_group == g)

    def summary(self) -> pd.DataFrame:
        """The table :func:`missionsim.campaign.summary.summarize` gives for the same runs."""
        rows = []
        metrics = self.metrics or []
        for g, first in enumerate(self.first_rows):
            at = self.group_pairs(g)
            several = at.size > 1  # map_units: None when the runs lie on one map
            n = int(self.runs[at].sum())
            goal = int(self.hits[at].sum())
            failed = int(self.failed[at].sum())
            lo, hi = _proportion_ci(self.hits[at], self.runs[at], several)
            row = {k: first[k] for k in self.group_keys}
            row.update(runs=n, maps=int(at.size) if several else 1, ok=int(self.ok[at].sum()),
                       failed=failed, goal_reached=goal,
                       success_rate=goal / n if n else math.nan,
                       success_ci95_low=lo, success_ci95_high=hi,
                       failure_rate=failed / n if n else math.nan)
            mo = self.moments
            for j, m in enumerate(metrics):
                count, mean, m2 = mo.count[at, j], mo.mean[at, j], mo.m2[at, j]
                _, xbar, sd, low, high = _mean_ci(count, mean, m2, several)
                if plugins.metric(m).share:
                    low, high = _proportion_ci(mo.above[at, j], count, several)
                row.update({f"{m}_mean": xbar, f"{m}_std": sd, f"{m}_ci95_low": low,
                            f"{m}_ci95_high": high})
            rows.append(row)
        return pd.DataFrame(rows)

    def nbytes(self) -> int:
        """The memory the aggregates hold (sums, sketches, samples)."""
        arrays = [self.runs, self.ok, self.failed, self.hits, self.moments.count,
                  self.moments.mean, self.moments.m2, self.moments.above]
        return (sum(a.nbytes for a in arrays) + sum(s.nbytes() for s in self.sketches.values())
                + sum(v.nbytes for s in self.samples for v in s.values()))


def _pooled(count: np.ndarray, mean: np.ndarray, m2: np.ndarray) -> tuple[float, float, float]:
    """The count, mean and sum of squared deviations of the union of the maps' values."""
    n = float(count.sum())
    if n == 0:
        return 0.0, math.nan, math.nan
    xbar = float(np.dot(count, mean) / n)
    return n, xbar, float(m2.sum() + np.dot(count, (mean - xbar) ** 2))


def _mean_ci(count: np.ndarray, mean: np.ndarray, m2: np.ndarray,
             clustered: bool) -> tuple[int, float, float, float, float]:
    """:func:`missionsim.campaign.intervals.mean_ci` from per-map moments."""
    n, xbar, ss = _pooled(count, mean, m2)
    if n == 0:
        return 0, math.nan, math.nan, math.nan, math.nan
    if n < 2:
        return int(n), xbar, math.nan, math.nan, math.nan
    sd = math.sqrt(ss / (n - 1))
    if clustered:
        has = count > 0
        e = count[has] * (mean[has] - xbar)  # each map's sum of residuals
        g = int(has.sum())
        dot = float(np.dot(e, e))
    else:  # every run its own unit: Σ e² is the sum of squared deviations
        g, dot = int(n), ss
    if g < 2:
        return int(n), xbar, sd, math.nan, math.nan
    half = t975(g - 1) * math.sqrt(g / (g - 1) * dot / (n * n))
    return int(n), xbar, sd, xbar - half, xbar + half


def _proportion_ci(hits: np.ndarray, count: np.ndarray, clustered: bool) -> tuple[float, float]:
    """:func:`missionsim.campaign.intervals.proportion_ci` from per-map counts."""
    n = float(count.sum())
    if not clustered:
        return wilson(int(hits.sum()), int(n))
    if n == 0:
        return math.nan, math.nan
    has = count > 0
    g = int(has.sum())
    if g < 2:
        return math.nan, math.nan
    p = float(hits.sum()) / n
    e = hits[has] - count[has] * p
    var = g / (g - 1) * float(np.dot(e, e)) / (n * n)
    srs = p * (1 - p) / (n - 1)
    deff = max(1.0, var / srs) if srs > 0 else 1.0
    n_eff = n / deff * (t975(n - 1) / t975(g - 1)) ** 2
    return wilson(p * n_eff, n_eff)


def needed(group_keys: Sequence[str]) -> Callable[[str, Any], bool]:
    """The columns of the runs table the aggregates read (for :func:`store.runs_batches`): the
    group keys, the maps, the identity the summary counts with, the numeric ones."""
    import pyarrow as pa

    named = {"case", "status", "outcome", "run", *group_keys}

    def keep(name: str, typ: Any) -> bool:
        numeric = pa.types.is_integer(typ) or pa.types.is_floating(typ)
        return name in named or name.startswith(MAP_PREFIX) or numeric

    return keep


def aggregate(batches: Iterable[pd.DataFrame], group_keys: Sequence[str],
              exclude: Sequence[str] = (), sketched: Sequence[str] = (),
              progress=None) -> Aggregates:
    """The :class:`Aggregates` of a stream of runs batches (``progress(rows)`` after each)."""
    agg = Aggregates(group_keys, exclude, sketched)
    for frame in batches:
        agg.update(frame)
        if progress is not None:
            progress(len(frame))
    return agg
