"""The health tick's noise in blocks (missionsim.kernel.noise.Normals): the same numbers, in the
same order, as the generator's own scalar draws (the oracle: a second generator of the same
seed, drawn one normal at a time)."""

from __future__ import annotations

import numpy as np
import pytest

from missionsim.kernel.noise import Normals


@pytest.mark.parametrize("block", [1, 3, 64])
def test_blocks_give_the_generator_s_own_scalar_draws(block):
    draws = Normals(np.random.default_rng(11), block=block)
    oracle = np.random.default_rng(11)
    kinds = np.random.default_rng(0).integers(0, 2, size=200)  # both calls, interleaved
    for k, kind in enumerate(kinds):
        if kind:
            loc, scale = float(k), 0.5 + k / 100
            assert draws.normal(loc, scale) == oracle.normal(loc, scale)
        else:
            assert draws.standard_normal() == oracle.standard_normal()
