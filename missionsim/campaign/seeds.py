"""Per-run seeds from the master seed and the run's identity alone (numpy ``SeedSequence``).

Every seed is ``SeedSequence(master, spawn_key=(stream, *identity))``: the stream tells noise, map
and sample draws apart, the identity is made of stable keys (the replication number, and hashes
of the case name, the sweep point's values and the sampled key).  Nothing depends on the order
in which runs are submitted or finish, nor on how many workers run them.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

#: Stream tags of the spawn key: what a seed is for.
NOISE, MAP, SAMPLE, DESIGN = 0, 1, 2, 3


def stable_key(value: Any) -> int:
    """A 64-bit key of a JSON-able value that is the same in every process and on every machine."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"))
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little")


def _sequence(master: int, *key: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(master, spawn_key=tuple(int(k) for k in key))


def _seed(ss: np.random.SeedSequence) -> int:
    """A non-negative 63-bit integer seed (fits int64 columns)."""
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def noise_seed(master: int, identity: tuple[int, ...]) -> int:
    """The mission's noise seed (``seed`` of the scenario) for a run identity."""
    return _seed(_sequence(master, NOISE, *identity))


def map_seed(master: int, map_index: int) -> int:
    """The ``map.seed`` of random map number ``map_index`` of a campaign."""
    return _seed(_sequence(master, MAP, map_index))


def sample_rng(master: int, dotted_key: str, identity: tuple[int, ...]) -> np.random.Generator:
    """The generator a ``[sample]`` key draws its value from, for a run identity."""
    return np.random.default_rng(_sequence(master, SAMPLE, stable_key(dotted_key), *identity))


def design_seed(master: int) -> int:
    """The seed of a campaign design's sample (the scrambling of Sobol' and Latin hypercube
    points, Morris's trajectories)."""
    return _seed(_sequence(master, DESIGN))
