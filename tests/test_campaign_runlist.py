"""The runs of a campaign held as columns (RunList): the same runs, seeds and fingerprint as
one RunSpec and one SeedSequence a run, which the reference expansion below computes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from campaign_kit import write_campaign

from missionsim.campaign import inputs, seeds
from missionsim.campaign.expansion import one_per_component_choice
from missionsim.campaign.model import RunSpec
from missionsim.campaign.spec import load_campaign


def reference_runs(c) -> list[RunSpec]:
    """The expansion one run at a time, as missionsim did it before RunList (the oracle)."""
    import itertools

    axes = [k for k in c.sweep if k not in c.linked]
    points = []
    for index in itertools.product(*(range(len(c.sweep[k])) for k in axes)):
        at = dict(zip(axes, index))
        points.append({k: c.sweep[k][at[c.linked.get(k, k)]] for k in c.sweep})
    runs = []
    for case in c.cases:
        for p, point in enumerate(points):
            for r in range(c.replications):
                identity = ((r,) if c.common_random_numbers else
                            (seeds.stable_key(case.name), seeds.stable_key(point), r))
                overrides = {**case.overrides, **point}
                for key, dist in c.sample.items():
                    overrides[key] = dist.draw(seeds.sample_rng(c.seed, key, identity))
                if c.maps:
                    overrides["map.seed"] = seeds.map_seed(c.seed, r % c.maps)
                seed = overrides.pop("seed") if "seed" in overrides else \
                    seeds.noise_seed(c.seed, identity)
                runs.append(RunSpec(len(runs), case.name, p, r, seed, overrides))
    return runs


SHAPES = {
    "cases and crn": ('[[case]]\nname = "a"\n"cost.w_time" = 1.0\n[[case]]\nname = "b%"\n'
                      'cost = { w_time = 0.0, w_prognosis = 1.0 }\n', 3, 2, ""),
    "sweep with a linked key, no crn": (
        '[sweep]\n"estimator.guess" = [0.4, 0.55]\n"vehicle.sensor_range" = [2, 3]\n'
        '"fault.initial_mean" = { with = "estimator.guess", values = [0.1, 0.2] }\n', 2, None,
        "common_random_numbers = false\n"),
    "sample and maps": ('[sample]\n"fault.initial_mean" = { dist = "norm", loc = 0.5, '
                        'scale = 0.1 }\n"vehicle.sensor_range" = { dist = "randint", low = 2, '
                        'high = 5 }\n', 5, 3, "common_random_numbers = false\n"),
    "a seed the cases set, a list value": (
        '[[case]]\nname = "s"\nseed = 41\n"vehicle.start" = [1, 0]\n[[case]]\nname = "t"\n'
        'seed = 42\n', 2, None, ""),
    "a swept seed": ('[sweep]\nseed = [5, 6, 7]\n', 1, None, ""),
    "a sampled seed": ('[sample]\nseed = { dist = "randint", low = 0, high = 99 }\n', 4, None,
                       ""),
    "a map file": ('[[case]]\nname = "m"\n"map.file" = "grid.csv"\n', 2, None, ""),
}


@pytest.mark.parametrize("shape", list(SHAPES))
def test_runs_and_fingerprint_are_those_of_one_spec_a_run(tmp_path, shape):
    body, reps, maps, top = SHAPES[shape]
    if "grid.csv" in body:  # a file the runs read: its path stands for its content
        tmp_path.mkdir(exist_ok=True)
        (tmp_path / "grid.csv").write_text("\n".join(",".join("0.2" for _ in range(10))
                                                     for _ in range(8)) + "\n")
    c = load_campaign(write_campaign(tmp_path, top + body, replications=reps, maps=maps))
    expected = reference_runs(c)
    runs = list(c.runs)
    assert runs == expected
    assert [type(s.seed) for s in runs] == [type(s.seed) for s in expected]
    assert c.runs[1:3] == tuple(expected[1:3]) and c.runs[-1] == expected[-1]
    assert c.runs == expected and len(c.runs) == len(expected)
    # the fingerprint as the whole JSON text of every spec gives it
    whole = inputs.fingerprint(c.base.to_dict(), [s.to_dict() for s in expected],
                               c.input_hashes, c.code)
    assert c.fingerprint == whole
    texts = list(c.runs.texts(lambda v: json.dumps(v, sort_keys=True)))
    assert texts == [json.dumps(s.to_dict(), sort_keys=True) for s in expected]
    ids = c.runs.identities()
    assert list(ids["case"]) == [s.case for s in expected]
    assert ids["replication"].tolist() == [s.replication for s in expected]
    assert list(ids["seed"]) == [s.seed for s in expected]
    assert one_per_component_choice(c.runs) == one_per_component_choice(expected)


def test_many_seeds_at_once_are_seedsequence_seeds():
    """spawn_seeds against numpy's SeedSequence, for keys of one and two words, zeros and
    masters of one and two words."""
    rng = np.random.default_rng(3)
    for trial in range(120):
        master = int(rng.integers(0, 2**63)) if trial % 3 else int(rng.integers(0, 10))
        n = int(rng.integers(1, 30))
        wide = rng.integers(0, 2**64, size=n, dtype=np.uint64)
        narrow = rng.integers(0, 2**32, size=n, dtype=np.uint64)
        keys = wide if trial % 2 else narrow
        keys[::3] = rng.integers(0, 3, size=len(keys[::3]))
        fixed = int(rng.integers(0, 2**64, dtype=np.uint64)) if trial % 5 else 0
        reps = np.arange(n, dtype=np.uint64)
        got = seeds.spawn_seeds(master, [seeds.NOISE, keys, fixed, reps])
        want = [int(np.random.SeedSequence(master, spawn_key=(0, int(k), fixed, int(r)))
                    .generate_state(1, np.uint64)[0] >> np.uint64(1))
                for k, r in zip(keys, reps)]
        assert got.tolist() == want


def test_the_terminal_bar_redraws_at_most_every_tenth_of_a_second(monkeypatch):
    """At 10^6 runs the bar may not redraw once a run (a redraw costs a millisecond or more):
    a thousand runs within one clock tick draw once, then the last run and the end draw."""
    import io

    from missionsim.campaign import progress

    clock = [100.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: clock[0])
    buf = io.StringIO()
    with progress.CampaignProgress("camp", 1001, mode="rich", stream=buf) as bar:
        draws = []
        monkeypatch.setattr(bar, "_draw_rich", lambda real=bar._draw_rich: (
            draws.append(bar.done), real()))
        for _ in range(1000):
            bar.advance()
        assert draws == [1]  # the first run; the next 999 within RICH_EVERY_S
        clock[0] += progress.RICH_EVERY_S
        bar.advance(failed=True)
        assert draws == [1, 1001]
    assert draws == [1, 1001, 1001] and "1001/1001" in buf.getvalue()


def test_group_labels_are_the_labels_of_every_row():
    """The report's labels, made once per group, are those made row by row (the oracle is
    the row-by-row apply the report used): ints, floats, text and NaN sweep values."""
    import pandas as pd

    from missionsim.report.figures import group_labels

    def row_by_row(runs, group_keys):
        def label(row):
            extra = ", ".join(f"{k.rsplit('.', 1)[-1]}={row[k]:g}" if isinstance(row[k], float)
                              else f"{k.rsplit('.', 1)[-1]}={row[k]}"
                              for k in group_keys if k != "case")
            return f"{row['case']}\n{extra}" if extra else str(row["case"])
        labels = runs.apply(label, axis=1)
        return labels, list(dict.fromkeys(labels))

    rng = np.random.default_rng(5)
    n = 300
    runs = pd.DataFrame({
        "case": rng.choice(["b", "a", "c"], n), "replication": np.arange(n),
        "fault.p1": rng.choice([0.5, 1.25, np.nan], n),
        "vehicle.sensor_range": rng.choice([2, 3], n),
        "map.file": rng.choice(["x.csv", "y.csv"], n), "damage": rng.random(n)})
    for keys in (["case"], ["case", "fault.p1"], ["case", "vehicle.sensor_range", "map.file"],
                 ["case", "fault.p1", "vehicle.sensor_range"]):
        got, names = group_labels(runs, keys)
        want, want_names = row_by_row(runs, keys)
        assert got.tolist() == want.tolist() and names == want_names
        assert (got.index == runs.index).all()
    assert group_labels(runs.iloc[:0], ["case"])[1] == []
