"""The conformal calibration of a scenario's prediction (``prognosis.unseen_terrain =
"conformal"``; docs/reference.md §2.5, docs/design.md).

:func:`calibration_table` simulates ``prognosis.calibration_missions`` missions of the scenario
with the point-value prediction (``unseen_terrain = "belief"``), each on its own random map drawn
like the scenario's (same size, terrain values and probabilities, start and goal) with its own
noise, the maps' and the noise's seeds from ``prognosis.calibration_seed`` on a stream of their
own (so they are none of the maps a scenario's ``map.seed`` or a campaign draws).  The calibration
missions fly without a critical fault, so that every one reaches the goal and its true end fault
is known, and with the scenario's own model: a ``[truth]`` is what the vehicle meets, which its
operator cannot simulate.  Each of their replans gives one score (true end fault - m0) / (FVaR - m0), kept in the
bin of the mission's progress at the replan
(:class:`~missionsim.planning.uncertainty.CalibrationTable`).

A table depends on the scenario but for its name, its noise seed, its map seed, its
critical fault and its ``[truth]``; it is computed once per process for each such scenario (the replications of a
campaign case, and the points of a sweep over ``fault.critical``, share theirs).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from missionsim.errors import ConfigError
from missionsim.planning.uncertainty import CalibrationTable, progress_of

if TYPE_CHECKING:
    from missionsim.config import Scenario

#: how a calibration mission is run: ``run(scenario, seed=...)`` gives a result with ``summary``
#: and ``plans`` (:func:`missionsim.kernel.mission.run_mission`, which hands itself in: this
#: module, which it imports, does not import it back)
RunMission = Callable[..., Any]

#: progress bins of a table, and the fewest scores a bin is left with (pooling its neighbours)
BINS = 20
MIN_SCORES = 50
#: the calibration missions' critical fault: none binds
NO_CRITICAL = 1e12
#: the spawn-key stream of the calibration seeds (the campaign's are 0, 1 and 2)
STREAM = 3


def calibration_seeds(seed: int, index: int) -> tuple[int, int]:
    """(map seed, noise seed) of calibration mission ``index``."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(STREAM, int(index)))
    a, b = ss.generate_state(2, np.uint64) >> np.uint64(1)
    return int(a), int(b)


def calibration_table(scenario: Scenario, run: RunMission) -> CalibrationTable:
    """The table of ``scenario`` (computed once per process for its settings), its missions
    flown by ``run``."""
    if scenario.map.file is not None:
        raise ConfigError(scenario.source, "prognosis.unseen_terrain",
                          "'conformal' calibrates on random maps drawn like the scenario's; a "
                          "map file has none (use a random map, or 'belief' / 'sampled')")
    base = scenario.to_dict()
    for key in ("name", "seed"):
        base.pop(key, None)
    base.get("map", {}).pop("seed", None)
    base.get("fault", {}).pop("critical", None)  # the calibration flies without one
    base.pop("truth", None)  # nor with the truth's parameters
    key = json.dumps(base, sort_keys=True, default=str)
    table = _TABLES.get(key)
    if table is None:
        if len(_TABLES) >= 32:  # the oldest goes
            _TABLES.pop(next(iter(_TABLES)))
        table = _TABLES[key] = _calibrate(scenario, run)
    return table


#: the tables computed in this process, by their scenario's settings
_TABLES: dict[str, CalibrationTable] = {}


def _calibrate(scenario: Scenario, run_mission: RunMission) -> CalibrationTable:
    p = scenario.prognosis
    fault = dataclasses.replace(scenario.fault, critical=NO_CRITICAL)
    # the planner's own model throughout: a [truth] is what the vehicle meets, not what its
    # operator can simulate
    base = dataclasses.replace(scenario, prognosis=dataclasses.replace(p, unseen_terrain="belief"),
                               fault=fault, truth=type(scenario.truth)())
    (x0, y0), (x1, y1) = scenario.vehicle.start, scenario.vehicle.goal
    start, goal = (int(x0), int(y0)), (int(x1), int(y1))
    progress: list[np.ndarray] = []
    scores: list[np.ndarray] = []
    done = 0
    index = 0
    while done < p.calibration_missions and index < 4 * p.calibration_missions:
        map_seed, noise = calibration_seeds(p.calibration_seed, index)
        index += 1
        sc = dataclasses.replace(base, map=dataclasses.replace(base.map, seed=map_seed))
        try:
            result = run_mission(sc, seed=noise)
        except ConfigError:  # a drawn map walls in the start or the goal: draw the next
            continue
        if result.summary["outcome"] != "goal_reached":
            continue
        plans = result.plans
        truth = float(result.summary["fault_eom_true"])
        m0 = plans["estimate_mean"].to_numpy()
        scale = plans["plan_fvar"].to_numpy() - m0
        ok = scale > 0
        progress.append(np.array([progress_of((x, y), start, goal)
                                  for x, y in zip(plans["x"], plans["y"])])[ok])
        scores.append((truth - m0[ok]) / scale[ok])
        done += 1
    if done == 0:
        raise ConfigError(scenario.source, "prognosis.unseen_terrain",
                          f"'conformal': none of {index} calibration missions reached the goal")
    return table_of(np.concatenate(progress), np.concatenate(scores), done)


def table_of(progress: np.ndarray, scores: np.ndarray, missions: int,
             bins: int = BINS, min_scores: int = MIN_SCORES) -> CalibrationTable:
    """The :class:`CalibrationTable` of scores at progress values: ``bins`` equal bins of
    [0, 1], each holding its own scores and, while it has fewer than ``min_scores``, those of
    the nearest bins on both sides."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, progress, side="right") - 1, 0, bins - 1)
    out = []
    for b in range(bins):
        width = 0
        while True:
            pick = np.abs(which - b) <= width
            if pick.sum() >= min_scores or width >= bins:
                break
            width += 1
        out.append(np.sort(scores[pick]))
    return CalibrationTable(edges=edges, scores=tuple(out), missions=missions)


def prepare_scenario(scenario: Scenario, run: RunMission) -> CalibrationTable | None:
    """What the scenario's missions share, computed before the first of them: its calibration
    table (``unseen_terrain = "conformal"``, its missions flown by ``run``; None otherwise), so
    that no mission's ``limits.run_seconds`` or ``wall_time_s`` counts it."""
    if scenario.prognosis.unseen_terrain == "conformal":
        return calibration_table(scenario, run)
    return None


def planner_arguments(scenario: Scenario, rng: np.random.Generator,
                      calibration: CalibrationTable | None) -> dict[str, Any]:
    """The Planner's keywords for the scenario's ``unseen_terrain``: the mission's generator
    of terrain draws, or the table :func:`prepare_scenario` gave."""
    mode = scenario.prognosis.unseen_terrain
    if mode == "sampled":
        return {"rng": rng}
    if mode == "conformal":
        return {"calibration": calibration}
    return {}
