"""``[sample]`` draws of many runs at once (missionsim.campaign.sampling, .seeds): every run's
value is the first draw of its own generator, ``default_rng(SeedSequence(master, spawn_key))``.
The oracle is that generator made and drawn from one run at a time, through scipy's ``rvs``."""

from __future__ import annotations

import numpy as np
import pytest

from missionsim.campaign import seeds
from missionsim.campaign.sampling import parse_distribution

DISTRIBUTIONS = [
    {"dist": "norm", "loc": 2.5, "scale": 0.3},
    {"dist": "uniform", "loc": -1, "scale": 3},
    {"dist": "lognorm", "s": 0.5, "scale": 2.0},
    {"dist": "truncnorm", "a": -1.0, "b": 2.0, "loc": 1.0},
    {"dist": "beta", "a": 2.0, "b": 5.0},
    {"dist": "gamma", "a": 0.7},  # a rejection sampler: several draws of its stream
    {"dist": "weibull_min", "c": 1.5},
    {"dist": "triang", "c": 0.3},
    {"dist": "loguniform", "a": 0.01, "b": 10.0},
    {"dist": "t", "df": 3},
    {"dist": "expon"},
    {"dist": "randint", "low": 0, "high": 10},
    {"dist": "poisson", "mu": 3.5},
    {"dist": "binom", "n": 20, "p": 0.3},
    {"dist": "geom", "p": 0.2},
]


@pytest.mark.parametrize("spec", DISTRIBUTIONS, ids=[d["dist"] for d in DISTRIBUTIONS])
def test_draws_of_many_runs_are_one_generator_a_run(spec):
    dist = parse_distribution(spec, "campaign.toml", "sample.x")
    master, key = 2**40 + 17, seeds.stable_key("fault.p1")
    reps = np.arange(300, dtype=np.uint64)
    words = seeds.spawn_states(master, [seeds.SAMPLE, key, 12345, 2**63 + 5, reps])
    got = dist.draws(words)
    want = [dist.draw(np.random.default_rng(np.random.SeedSequence(
        master, spawn_key=(seeds.SAMPLE, key, 12345, 2**63 + 5, r)))) for r in range(300)]
    assert got == want
    assert [type(v) for v in got] == [type(v) for v in want]
    assert len(set(got)) > 1  # not one value: every run has its own stream


def test_seed_words_and_pcg64_states_are_seedsequences():
    reps = np.arange(50, dtype=np.uint64)
    for keys in ([seeds.SAMPLE, 7, reps], [seeds.SAMPLE, 2**64 - 1, 0, reps], [1, reps * 2**33]):
        words = seeds.spawn_states(99, keys)
        for i in (0, 17, 49):
            spawn = tuple(int(k[i]) if isinstance(k, np.ndarray) else k for k in keys)
            ss = np.random.SeedSequence(99, spawn_key=spawn)
            assert words[i].tolist() == ss.generate_state(4, np.uint64).tolist()
            assert seeds.pcg64_state(words[i]) == np.random.PCG64(ss).state
