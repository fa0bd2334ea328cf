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


# ---- many seeds at once -----------------------------------------------------------------------
# numpy's SeedSequence (numpy/random/bit_generator.pyx: mix_entropy, generate_state) computed
# for many spawn keys at once with uint32 arrays: the same seeds as one SeedSequence a run, in
# a fraction of the time at 10^6 runs.  Every call checks its first seed against SeedSequence
# itself (and computes them one by one if it differed, as in a numpy that changed it).

_POOL = 4
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_MASK = 0xFFFFFFFF


def _words(value: int) -> list[int]:
    """The uint32 words of a non-negative integer, lowest first (0: one word)."""
    out = [value & _MASK]
    value >>= 32
    while value:
        out.append(value & _MASK)
        value >>= 32
    return out


def _state_of_entropy(entropy: np.ndarray, words: int) -> list[np.ndarray]:
    """``SeedSequence.generate_state(words, uint32)`` of each row of uint32 ``entropy`` (the
    assembled entropy: the master's words padded to the pool size, then the spawn key's
    words), word by word."""
    rows, width = entropy.shape
    h = _INIT_A

    def hashmix(value: np.ndarray) -> np.ndarray:
        nonlocal h
        value = value ^ np.uint32(h)
        h = (h * _MULT_A) & _MASK
        value = value * np.uint32(h)
        return value ^ (value >> np.uint32(16))

    def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r: np.ndarray = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
        return r ^ (r >> np.uint32(16))

    with np.errstate(over="ignore"):
        pool = [hashmix(entropy[:, i]) if i < width else hashmix(np.zeros(rows, np.uint32))
                for i in range(_POOL)]
        for src in range(_POOL):
            for dst in range(_POOL):
                if src != dst:
                    pool[dst] = mix(pool[dst], hashmix(pool[src]))
        for src in range(_POOL, width):
            for dst in range(_POOL):
                pool[dst] = mix(pool[dst], hashmix(entropy[:, src]))
        hb = _INIT_B
        state = []
        for i in range(words):  # generate_state cycles through the pool
            value = pool[i % _POOL] ^ np.uint32(hb)
            hb = (hb * _MULT_B) & _MASK
            value = value * np.uint32(hb)
            state.append(value ^ (value >> np.uint32(16)))
    return state


def _seeds_of_entropy(entropy: np.ndarray) -> np.ndarray:
    """``_seed(SeedSequence)`` of each row of uint32 ``entropy`` (see :func:`_state_of_entropy`):
    generate_state(1, uint64) is two words, lowest first."""
    low, high = (w.astype(np.uint64) for w in _state_of_entropy(entropy, 2))
    return (low | (high << np.uint64(32))) >> np.uint64(1)


def spawn_seeds(master: int, keys: list[np.ndarray | int]) -> np.ndarray:
    """``_seed(SeedSequence(master, spawn_key=(k0[i], k1[i], ...)))`` for every row ``i``:
    each of ``keys`` a non-negative integer (the same in every row) or an array of them (one
    per row, below 2^64).  An int64 array."""
    n = max([1, *(len(k) for k in keys if isinstance(k, np.ndarray))])
    out = _spawn(master, keys, _seeds_of_entropy, np.empty(n, dtype=np.int64))
    first = tuple(int(k[0]) if isinstance(k, np.ndarray) else int(k) for k in keys)
    if int(out[0]) != _seed(_sequence(master, *first)):  # pragma: no cover - another numpy
        return np.fromiter((_seed(_sequence(master, *(int(k[i]) if isinstance(k, np.ndarray)
                                                      else int(k) for k in keys)))
                            for i in range(n)), np.int64, n)
    return out


def spawn_states(master: int, keys: list[np.ndarray | int]) -> np.ndarray:
    """``SeedSequence(master, spawn_key=(k0[i], ...)).generate_state(4, uint64)`` for every
    row ``i`` (as :func:`spawn_seeds`): the words a ``PCG64`` is seeded with, (n, 4) uint64."""
    n = max([1, *(len(k) for k in keys if isinstance(k, np.ndarray))])

    def words(entropy: np.ndarray) -> np.ndarray:
        w = [x.astype(np.uint64) for x in _state_of_entropy(entropy, 8)]
        return np.stack([w[2 * i] | (w[2 * i + 1] << np.uint64(32)) for i in range(4)], 1)

    return _spawn(master, keys, words, np.empty((n, 4), dtype=np.uint64))


def _spawn(master: int, keys: list[np.ndarray | int], of_entropy: Any,
           out: np.ndarray) -> np.ndarray:
    """``of_entropy`` of the entropy of every row's spawn key, into ``out``."""
    n = len(out)
    columns = [np.asarray(k, dtype=np.uint64) if isinstance(k, np.ndarray)
               else np.full(n, k, dtype=object) for k in keys]
    run = _words(master)
    run += [0] * (_POOL - len(run))
    # rows whose keys take the same number of words share one entropy matrix
    wide = [np.asarray(c >= (1 << 32)) if c.dtype != object else
            np.full(n, int(c[0]) >= (1 << 32)) for c in columns]
    signature = np.zeros(n, dtype=np.int64)
    for bit, w in enumerate(wide):
        signature |= w.astype(np.int64) << bit
    for sig in np.unique(signature):
        rows = np.flatnonzero(signature == sig)
        parts = [np.tile(np.array(run, np.uint32), (len(rows), 1))]
        for c in columns:
            if c.dtype == object:
                words = np.array(_words(int(c[0])), np.uint32)
                parts.append(np.tile(words, (len(rows), 1)))
                continue
            v = c[rows]
            low = (v & np.uint64(_MASK)).astype(np.uint32)[:, None]
            if v[0] >= (1 << 32):
                parts.append(np.hstack([low, (v >> np.uint64(32)).astype(np.uint32)[:, None]]))
            else:
                parts.append(low)
        out[rows] = of_entropy(np.hstack(parts)).astype(out.dtype)
    return out


#: numpy's PCG64: its 128-bit LCG multiplier (pcg64.h, PCG_DEFAULT_MULTIPLIER_128)
_PCG_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_M128 = (1 << 128) - 1


def pcg64_state(words: np.ndarray) -> Any:
    """The ``PCG64.state`` of a generator seeded with the 4 uint64 ``words`` of a
    SeedSequence (numpy's pcg64_set_seed: the state and increment as pcg64_srandom_r makes
    them), so one generator can be set to each run's stream instead of a new one a run."""
    s0, s1, s2, s3 = (int(w) for w in words)
    inc = ((((s2 << 64) | s3) << 1) | 1) & _M128
    state = (((inc + ((s0 << 64) | s1)) & _M128) * _PCG_MULT + inc) & _M128
    return {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
            "has_uint32": 0, "uinteger": 0}


def noise_seeds(master: int, identities: list[np.ndarray | int]) -> np.ndarray:
    """:func:`noise_seed` of many identities at once (see :func:`spawn_seeds`)."""
    return spawn_seeds(master, [NOISE, *identities])
