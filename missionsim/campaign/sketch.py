"""A mergeable quantile sketch with a deterministic rank-error bound, for tables too large to hold.

The sketch is a stack of *compactors* (Manku, Rajagopalan and Lindsay's merge-and-reduce, as in
Karnin, Lang and Liberty's KLL, with every level the same capacity ``k``): level ``h`` holds
items of weight ``2**h``.  Values enter level 0; when a level holds ``k`` items or more it is
sorted and compacted: one item in two (the even or the odd positions, by a coin drawn from the
sketch's seeded generator) moves up a level with twice the weight, the others are dropped (an
odd item out stays).  The exact count, minimum and maximum are kept beside.

**Error bound** (deterministic, whatever the coins).  Let R(v) be the number of values ≤ v (or
< v) and R̃(v) the weight of the kept items ≤ v (< v).  A compaction of sorted items of weight
``w`` changes R̃(v) for any v by 0 or ±w, since the items ≤ v are a prefix of the sorted run:
w·c becomes 2w·⌈c/2⌉ or 2w·⌊c/2⌋.  So |R̃(v) − R(v)| ≤ the sum of the weights of all the
compactions made, which the sketch adds up exactly (:attr:`QuantileSketch.rank_error`, in
values).  Each compaction at level h takes at least ``k`` items of weight 2^h and the weight
that passes through a level is at most n, so there are at most n / (k·2^h) of them and

    rank_error ≤ H · n / k,       H = the number of levels that ever compacted ≈ log2(n / k).

:meth:`~QuantileSketch.quantile` returns the smallest kept item y with R̃(y) ≥ q·n; then
R(y) ≥ q·n − rank_error and #{x < y} < q·n + rank_error, i.e. y lies between the exact
(inverted-CDF) quantiles at q − ε and q + ε, ε = rank_error / n.  With ``k = 2048`` that is at
most 0.5 % of the values at 10^6 (H ≤ 9); the coins make the errors cancel, so the error met is
usually far smaller.  Merging two sketches (:meth:`~QuantileSketch.merge`) stacks their levels
and compacts again: the union's bound is the sum of the two bounds plus that of the new
compactions, so the same guarantee holds for any order of updates and merges.

Memory is at most ``k`` items per level: ``8·k·(H + 1)`` bytes, growing with log n only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Items per level: the rank error is at most log2(n/k)/k of the values (0.5 % at 10^6).
K = 2048


class QuantileSketch:
    """The distribution of a stream of floats (non-finite values are left out), in bounded
    memory: :meth:`update` with arrays, :meth:`merge` another, :meth:`quantile` and
    :meth:`rank` within :attr:`rank_error` values of the exact ones."""

    def __init__(self, k: int = K, seed: int = 0) -> None:
        if k < 2 or k % 2:
            raise ValueError(f"k must be an even number ≥ 2, not {k}")
        self.k = k
        self.rng = np.random.default_rng(seed)
        self.levels: list[np.ndarray] = [np.empty(0)]
        self.n = 0
        self.min = math.inf
        self.max = -math.inf
        self.rank_error = 0  # the sum of the weights of the compactions: the bound, in values

    def __len__(self) -> int:
        return self.n

    def update(self, values: np.ndarray) -> None:
        """Add the finite ``values``."""
        x = np.asarray(values, dtype=float).ravel()
        x = x[np.isfinite(x)]
        if not x.size:
            return
        self.n += x.size
        self.min = min(self.min, float(x.min()))
        self.max = max(self.max, float(x.max()))
        self.levels[0] = np.concatenate([self.levels[0], x])
        self._compress()

    def merge(self, other: QuantileSketch) -> None:
        """Add every value ``other`` summarises (``other`` is left as it was)."""
        if other.k != self.k:
            raise ValueError(f"cannot merge sketches of k = {self.k} and k = {other.k}")
        self.n += other.n
        self.min = min(self.min, other.min)
        self.max = max(self.max, other.max)
        self.rank_error += other.rank_error
        while len(self.levels) < len(other.levels):
            self.levels.append(np.empty(0))
        for h, items in enumerate(other.levels):
            self.levels[h] = np.concatenate([self.levels[h], items])
        self._compress()

    def _compress(self) -> None:
        h = 0
        while h < len(self.levels):
            items = self.levels[h]
            if items.size >= self.k:
                items = np.sort(items)
                kept = items[-1:] if items.size % 2 else items[:0]  # an odd item out stays
                pairs = items[: items.size - kept.size]
                up = pairs[int(self.rng.integers(2))::2]
                self.levels[h] = kept
                if h + 1 == len(self.levels):
                    self.levels.append(np.empty(0))
                self.levels[h + 1] = np.concatenate([self.levels[h + 1], up])
                self.rank_error += 1 << h
            h += 1

    def _weighted(self) -> tuple[np.ndarray, np.ndarray]:
        """The kept items, sorted, and their cumulative weights."""
        items = np.concatenate(self.levels)
        weights = np.concatenate([np.full(a.size, 1 << h, dtype=np.int64)
                                  for h, a in enumerate(self.levels)])
        order = np.argsort(items, kind="stable")
        return items[order], np.cumsum(weights[order])

    def quantile(self, q: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """The ``q`` quantiles (0 ≤ q ≤ 1): the smallest value whose estimated rank reaches
        q·n; q = 0 and q = 1 give the exact minimum and maximum; NaN for an empty sketch."""
        qs = np.atleast_1d(np.asarray(q, dtype=float))
        if self.n == 0:
            return np.full(qs.shape, math.nan)
        items, cum = self._weighted()
        at = np.searchsorted(cum, qs * self.n, side="left")
        out = items[np.minimum(at, items.size - 1)]
        out = np.where(qs <= 0, self.min, np.where(qs >= 1, self.max, out))
        return np.clip(out, self.min, self.max)

    def rank(self, v: float | np.ndarray) -> np.ndarray:
        """The estimated number of values ≤ ``v``."""
        if self.n == 0:
            return np.zeros(np.shape(np.atleast_1d(v)))
        items, cum = self._weighted()
        at = np.searchsorted(items, np.atleast_1d(np.asarray(v, dtype=float)), side="right")
        return np.where(at > 0, cum[np.maximum(at - 1, 0)], 0)

    def items(self) -> np.ndarray:
        """The kept items with the exact minimum and maximum, sorted (for a figure's whiskers:
        the values nearest a threshold the sketch still holds)."""
        if self.n == 0:
            return np.empty(0)
        return np.unique(np.concatenate([*self.levels, [self.min, self.max]]))

    def epsilon(self) -> float:
        """The rank error bound as a fraction of the values (0 for an empty sketch)."""
        return self.rank_error / self.n if self.n else 0.0

    def nbytes(self) -> int:
        """The memory the kept items take."""
        return sum(a.nbytes for a in self.levels)
