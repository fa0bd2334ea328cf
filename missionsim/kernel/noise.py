"""A generator's standard normal draws taken in blocks, for the health tick's noise.

A health tick draws one standard normal for the truth's process noise and one for the
measurement: two calls into numpy per tick, each costing more than the tick's arithmetic.
:class:`Normals` draws them a block at a time from the same generator and hands them out one by
one: the same numbers in the same order (numpy's ``Generator`` gives the same stream whether
its normals are drawn one at a time or as an array, and ``normal(loc, scale)`` is
``loc + scale * standard_normal()``); only the generator's state after the mission differs,
which nothing reads.  The monitor uses it only where it knows every draw made from the
generator (docs/design.md).
"""

from __future__ import annotations

import numpy as np

#: Draws per block: a paper mission's ~100 ticks take two blocks.
BLOCK = 64


class Normals:
    """``standard_normal()`` and ``normal(loc, scale)`` scalars of ``rng``, drawn in blocks."""

    def __init__(self, rng: np.random.Generator, block: int = BLOCK) -> None:
        self.rng = rng
        self.block = int(block)
        self._draws: list[float] = []
        self._next = 0

    def standard_normal(self) -> float:
        """The generator's next standard normal."""
        if self._next == len(self._draws):
            self._draws = self.rng.standard_normal(self.block).tolist()
            self._next = 0
        z = self._draws[self._next]
        self._next += 1
        return z

    def normal(self, loc: float = 0.0, scale: float = 1.0) -> float:
        """The generator's next normal of mean ``loc`` and standard deviation ``scale``
        (:meth:`standard_normal`'s draw, inline: a health tick calls this)."""
        if self._next == len(self._draws):
            self._draws = self.rng.standard_normal(self.block).tolist()
            self._next = 0
        z = self._draws[self._next]
        self._next += 1
        return loc + scale * z
