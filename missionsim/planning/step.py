"""One receding-horizon step of the prognosis-enhanced planner (SPEC 2.4; paper sections III, V).

At position s, with the belief already updated by the sensor sweep:

1. candidates s': window nodes that s reaches by one straight segment entering no observed
   obstacle;
2. one cost-to-go field per speed from the goal over the belief map;
3. every pair (s', v) scored exactly along the whole plan s -> s' -> goal driven at v: time T,
   terrain D and, from the prognoser, FVaR_alpha P and the RUL at the end of the mission;
4. feasible pairs (P < critical) compete; T, D, P are min-max normalised and J is the cost
   function's weighted sum; ties go to the plan with the least total weighted edge cost (the
   field's own numbers), then to the earlier speed, then to the lower node index.  When no pair
   is feasible, ``planner.when_infeasible`` decides: "accomplish" (the default) takes the pair
   with the least predicted remaining plan length at failure, max(0, length - v RUL), ties to
   J; "survive" the pair with the least prognosis term P (most life kept), ties to the
   remaining length, then J; "least_cost" lets every pair compete on J;
5. the vehicle executes s -> s' only up to s'', where the segment leaves the implementation area.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from missionsim.planning import gridfield, plain
from missionsim.planning.costs import Scales
from missionsim.planning.costtogo import Q_INF, CellRates, CornerGraph, quantum_for
from missionsim.planning.dstar import IncrementalField
from missionsim.planning.execution import exit_point
from missionsim.planning.fieldplans import fieldstar_profiles
from missionsim.planning.fieldrepair import IncrementalFieldDStar
from missionsim.planning.fieldstar import field_dstar, field_dstar_reference
from missionsim.planning.window import first_pieces, scatter_memoised, window_candidates
from missionsim.world.geometry import load
from missionsim.world.grid import Grid

#: How the cost-to-go field is computed: repaired incrementally (D* Lite), from scratch, or
#: "auto" (incremental on maps of more than AUTO_INCREMENTAL nodes).  All give identical plans.
#: "reference" runs the plain numpy/scipy versions of every planning kernel instead (slow; the
#: oracle that the compiled path is tested against).
FIELDS = ("auto", "incremental", "dijkstra", "reference")
AUTO_INCREMENTAL = 4096
#: Rates are memoised per terrain value for batches of at most this many cells, up to this many
#: distinct values (a raster of continuous terrain skips the memo).
RATE_MEMO_BATCH = 512
RATE_MEMO_SIZE = 4096
#: Relative tolerance under which two costs J count as tied.
TIE = 1e-9
#: What a replan did (plans.parquet ``mode``): some pair was feasible; or none was, and the
#: ``planner.when_infeasible`` rule chose.
MODES = ("feasible", "accomplish", "survive", "least_cost")


class PlanProfiles(NamedTuple):
    """Every plan s -> s' -> goal, speed-major (pair p = speed * n + candidate); +inf time,
    terrain and weight (and no ticks) where s' cannot reach the goal on the belief."""

    time: np.ndarray      # T (s)
    terrain: np.ndarray   # D, the terrain cost
    weight: np.ndarray    # the plan's total weighted edge cost, in the cost-to-go field's units
    n_ticks: np.ndarray   # health ticks from the last tick boundary to the end of the plan
    drives: np.ndarray    # (pairs, horizon) fault-model drive per tick


def first_least(keys: list[tuple[np.ndarray, bool]]) -> int:
    """The first index that is least by ``keys[0]``, ties (within :data:`TIE`) broken by the
    next keys in turn, then by position.  Each key is (values, absolute): an absolute key counts
    values within TIE * max(1, |min|) as tied, a relative one within TIE * |min|."""
    values, absolute = keys[0]
    best = int(np.argmin(values))
    lo = float(values[best])
    tied = values <= lo + TIE * (max(1.0, abs(lo)) if absolute else abs(lo))
    if np.count_nonzero(tied) == 1:  # the common case: one winner
        return best
    rows = np.flatnonzero(tied)
    for values, absolute in keys[1:]:
        if rows.size == 1:
            break
        v = values[rows]
        lo = float(v.min())
        rows = rows[v <= lo + TIE * (max(1.0, abs(lo)) if absolute else abs(lo))]
    return int(rows[0])


@dataclass(frozen=True)
class Decision:
    """The outcome of one replan."""

    target: tuple[float, float]       # s'
    execute_to: tuple[float, float]   # s''
    speed: float
    speed_index: int
    cost: float
    plan_time: float
    plan_terrain: float
    plan_fvar: float
    plan_rul: float                   # seconds from now; the plan's horizon when censored
    plan_rul_censored: bool
    candidates: int                   # (node, speed) pairs scored
    feasible: int                     # of which feasible
    plan_rul_censored_fraction: float = float("nan")  # RUL mass censored at the horizon
    mode: str = "feasible"            # one of MODES
    plan_fault_mean: float = float("nan")  # predicted mean fault at the end of the plan
    plan_fault_var: float = float("nan")   # and its variance


class Planner:
    """The receding-horizon planner of one mission."""

    def __init__(self, grid: Grid, scenario, fault_model, prognoser, cost_fn,
                 field: str = "auto") -> None:
        if field not in FIELDS:
            raise ValueError(f"field must be one of {FIELDS}, got {field!r}")
        #: the Field D* interpolation (SPEC 2.4 step 3) in place of the corner graph
        self.interpolated = scenario.planner.cost_to_go == "field_dstar"
        if field == "auto":  # the Field D* repair never beat recomputing (docs/design.md)
            big = (grid.width + 1) * (grid.height + 1) > AUTO_INCREMENTAL
            field = "incremental" if big and not self.interpolated else "dijkstra"
        self.field = field
        self.grid = grid
        self.fault_model = fault_model
        self.prognoser = prognoser
        self.cost_fn = cost_fn
        self.speeds = np.asarray(scenario.vehicle.speeds, dtype=float)
        self.sensor_range = float(scenario.vehicle.sensor_range)
        self.dt = float(scenario.health.dt)
        self.when_infeasible = scenario.planner.when_infeasible
        self.goal = (int(scenario.vehicle.goal[0]), int(scenario.vehicle.goal[1]))
        self.start = (int(scenario.vehicle.start[0]), int(scenario.vehicle.start[1]))
        self._graph: CornerGraph | None = None  # explicit graph, for the reference path only
        self.quantum: float | None = None
        self.rates: CellRates | None = None
        self.goal_index = grid.node_index(*self.goal)
        self.scales: Scales | None = None
        self.last_prediction = None  # the prognoser's Prediction of every pair at the last replan
        self.last_fields: tuple[np.ndarray, np.ndarray] | None = None  # (dist, rate)
        self._incremental: IncrementalField | None = None
        self._field_repair: IncrementalFieldDStar | None = None
        #: (wall seconds of each replan, of which the cost-to-go field), in replan order
        self.timing: list[tuple[float, float]] = []
        self._field_s = 0.0

    # -- scales ---------------------------------------------------------------------------
    def _scales(self, belief_terrain: np.ndarray) -> Scales:
        dist = math.dist(self.start, self.goal)
        free = belief_terrain[belief_terrain < self.grid.obstacle]
        te_min = float(free.min()) if free.size else 1.0
        time = dist / float(self.speeds.max())
        terrain = dist * te_min if dist * te_min > 0 else max(dist, 1.0)
        damage = float(np.min(self.fault_model.proxy(load(te_min, self.speeds), dist / self.speeds)))
        if not (damage > 0 and np.isfinite(damage)):
            damage = 1.0
        return Scales(time=max(time, 1e-12), terrain=terrain, damage=damage)

    def prepare(self, belief_terrain: np.ndarray) -> None:
        """Fix the mission's field scales, rates and weight quantum (at the first replan)."""
        self.scales = self._scales(belief_terrain)
        self.rates = CellRates(self.speeds, self.cost_fn, self.fault_model, self.scales)
        n_nodes = (self.grid.width + 1) * (self.grid.height + 1)
        self.quantum = quantum_for(self._max_edge_weight(), n_nodes)
        n_cells = self.grid.width * self.grid.height
        self._te = np.full(n_cells, np.nan)  # the terrain the rates below were computed for
        self._fresh = True
        # the memo of rates by terrain value: sorted values, and their rates column by column
        self._memo_values = np.zeros(0)
        self._memo_rates = (np.zeros((self.speeds.size, 0)), np.zeros((self.speeds.size, 0)))
        self._rate = np.zeros((self.speeds.size, n_cells))
        self._drive_rate = np.zeros((self.speeds.size, n_cells))
        self._memo = np.zeros((self.speeds.size, n_nodes, 5), dtype=np.int32)
        self._tails = np.zeros((self.speeds.size, n_nodes, 2))
        self._stack = np.zeros(n_nodes, dtype=np.int64)
        self._stamp = 0
        if self.field == "incremental" and self.interpolated:
            self._field_repair = IncrementalFieldDStar(self.grid.width, self.grid.height,
                                                       self.goal_index, self.speeds.size)
            self._cc = np.full((self.speeds.size, n_cells), np.inf)
        if self.field == "incremental" and not self.interpolated:
            lower = self.rates.rates(np.linspace(0.0, self.grid.obstacle, 65))[0].min(axis=1)
            rho = math.sqrt(2.0) * self.sensor_range + 1e-9  # octile radius of the window
            self._incremental = IncrementalField(self.grid.width, self.grid.height,
                                                 self.goal_index, self.grid.obstacle,
                                                 self.quantum, lower, rho, int(Q_INF))

    def _refresh_rates(self, terrain: np.ndarray, changed: np.ndarray | None) -> np.ndarray:
        """Recompute the rates of the cells whose belief changed; returns those cells."""
        assert self.rates is not None, "prepare() comes first"
        te = terrain.ravel()
        if changed is None or self._fresh:
            changed = np.flatnonzero(te != self._te)  # every cell the first time (NaN)
            self._fresh = False
        if changed.size:
            values = te[changed]
            if not self._scatter_memoised(values, changed):
                rate, drive_rate = self.rates.rates(values)
                self._rate[:, changed] = rate
                self._drive_rate[:, changed] = drive_rate
            self._te[changed] = values
        return changed

    def _scatter_memoised(self, values: np.ndarray, cells: np.ndarray) -> bool:
        """Write the rates of ``cells`` (terrain ``values``) from the memo of rates by terrain
        value (a cell's rates depend on its terrain alone, and a map holds few distinct values),
        adding the values it lacks; False (nothing written) for a batch too large for the memo,
        or once the map has shown too many distinct values."""
        assert self.rates is not None
        if values.size > RATE_MEMO_BATCH or self._memo_values.size > RATE_MEMO_SIZE:
            return False
        known, known_rate, known_drive = self._memo_values, *self._memo_rates
        if not scatter_memoised(self._rate, self._drive_rate, known, known_rate, known_drive,
                                values, cells):
            new = np.setdiff1d(values, known)  # sorted, distinct
            rate, drive_rate = self.rates.rates(new)
            merged = np.concatenate([known, new])
            order = np.argsort(merged, kind="stable")
            self._memo_values = merged[order]
            self._memo_rates = (np.ascontiguousarray(np.concatenate([known_rate, rate], 1)[:, order]),
                                np.ascontiguousarray(np.concatenate([known_drive, drive_rate], 1)[:, order]))
            if not scatter_memoised(self._rate, self._drive_rate, self._memo_values,
                                    *self._memo_rates, values, cells):
                return False  # values the memo cannot hold (NaN)
        return True

    def _max_edge_weight(self) -> float:
        """An upper bound of any edge weight this mission can meet: the longest edge on terrain
        at the obstacle threshold (unknown cells are believed below it) at the worst speed."""
        te = np.full(self.speeds.size, self.grid.obstacle)
        length = np.full(self.speeds.size, math.sqrt(2.0))
        dur = length / self.speeds
        damage = self.fault_model.proxy(load(te, self.speeds), dur)
        w = self.cost_fn.edge_weight(length, te, dur, damage, self.scales)
        return float(np.max(w))

    # -- candidates -----------------------------------------------------------------------
    def candidates(self, s: tuple[float, float], belief) -> tuple[np.ndarray, object]:
        """Window nodes reachable from s by one straight segment entering no observed obstacle.

        Returns the node coordinates (n, 2), sorted by node index, and their traversals
        (compiled, :func:`missionsim.planning.window.window_candidates`; the plain numpy version
        with ``field="reference"``).
        """
        if self.field != "reference":
            nodes, tr = window_candidates(s, self.sensor_range, self.grid.width, self.grid.height,
                                          belief.observed.reshape(-1),
                                          self.grid.blocked.reshape(-1))
            return nodes, tr
        return plain.candidates(self, s, belief)

    # -- the step -------------------------------------------------------------------------
    def step(self, s: tuple[float, float], belief, phase: float, partial_drive: float) -> Decision | None:
        """Plan from s; ``phase`` is the time since the last health tick, ``partial_drive`` the
        drive already applied in the current tick.  None when there is no route.

        Appends (wall seconds of the step, of which the cost-to-go field) to :attr:`timing`."""
        t0 = time.perf_counter()
        self._field_s = 0.0
        try:
            return self._step(s, belief, phase, partial_drive)
        finally:
            self.timing.append((time.perf_counter() - t0, self._field_s))

    def _step(self, s, belief, phase: float, partial_drive: float) -> Decision | None:
        if self.scales is None:
            self.prepare(belief.terrain)
        nodes, tr = self.candidates(s, belief)
        if nodes.shape[0] == 0:
            return None
        if self.interpolated:
            prof = self.profiles_field_dstar(nodes, tr, belief.terrain, phase, partial_drive,
                                             belief.changed)
        elif self.field == "reference":
            prof = self.profiles_reference(nodes, tr, belief.terrain, phase, partial_drive)
        else:
            prof = self.profiles(s, nodes, tr, belief.terrain, phase, partial_drive,
                                 changed=belief.changed)
        T, D, W, n_ticks, drives = prof
        scored = np.flatnonzero(np.isfinite(T))
        if scored.size == 0:
            return None
        if scored.size < T.size:  # some s' cannot reach the goal on the belief
            T, D, W = T[scored], D[scored], W[scored]
            n_ticks, drives = n_ticks[scored], drives[scored]
        pred = self.prognoser.predict(drives, n_ticks)
        self.last_prediction = pred
        term = getattr(self.cost_fn, "prognosis_term", None)  # e.g. CVaR in place of FVaR
        P = pred.fvar if term is None else term(pred)
        feasible = self.cost_fn.feasible(pred, self.fault_model.critical)
        n_feasible = int(np.count_nonzero(feasible))
        mode = "feasible" if n_feasible else self.when_infeasible
        if 0 < n_feasible < T.size:  # only the feasible pairs compete
            competing = np.flatnonzero(feasible)
            T_c, D_c, P_c, W_c = T[competing], D[competing], P[competing], W[competing]
        else:  # all compete: every pair is feasible, or none is
            competing = None
            T_c, D_c, P_c, W_c = T, D, P, W
        J = self.cost_fn.score(T_c, D_c, P_c)
        j_min = float(J.min())  # NaN when any J is
        if not math.isfinite(j_min):
            name = getattr(self.cost_fn, "name", type(self.cost_fn).__name__)
            raise ValueError(f"cost function {name!r} gave a non-finite cost J "
                             f"({j_min}) to the pairs of a replan")
        keys = [(J, True), (W_c, False)]  # J, then the plan's weighted edge cost
        if mode in ("accomplish", "survive"):  # the least predicted remaining length at failure
            speeds = self.speeds[scored // nodes.shape[0]]
            keys.insert(0, (self.remaining_at_failure(T, speeds, pred, phase), True))
            if mode == "survive":  # before it, the least prognosis term: keep the most life
                keys.insert(0, (np.asarray(P, dtype=float), True))
        first = first_least(keys)
        win = first if competing is None else int(competing[first])
        speed_index, node = divmod(int(scored[win]), nodes.shape[0])
        target = (float(nodes[node, 0]), float(nodes[node, 1]))
        censored = bool(pred.censored[win])
        rul = T[win] if censored else float(pred.rul_ticks[win] * self.dt - phase)
        cens_frac = (float(pred.censored_fraction[win]) if pred.censored_fraction is not None
                     else float("nan"))
        return Decision(
            target=target,
            execute_to=exit_point(s, target),
            speed=float(self.speeds[speed_index]),
            speed_index=speed_index,
            cost=float(J[first]),
            plan_time=float(T[win]),
            plan_terrain=float(D[win]),
            plan_fvar=float(pred.fvar[win]),
            plan_rul=float(rul),
            plan_rul_censored=censored,
            candidates=int(T.size),
            feasible=n_feasible,
            plan_rul_censored_fraction=cens_frac,
            mode=mode,
            plan_fault_mean=float(pred.mean[win]),
            plan_fault_var=float(pred.var[win]),
        )

    def remaining_at_failure(self, T: np.ndarray, speeds: np.ndarray, pred,
                             phase: float) -> np.ndarray:
        """The plan length still to drive when the predicted alpha-quantile reaches the critical
        fault, max(0, length - v RUL) = v max(0, T - RUL), for each pair (0 when the RUL is
        censored at the plan's horizon: the plan is predicted to end first)."""
        rul = pred.rul_ticks * self.dt - phase
        return np.where(pred.censored, 0.0, speeds * np.maximum(T - np.maximum(rul, 0.0), 0.0))

    def profiles(self, s: tuple[float, float], nodes: np.ndarray, tr, terrain: np.ndarray,
                 phase: float, partial: float, changed: np.ndarray | None = None
                 ) -> PlanProfiles:
        """Every plan s -> s' -> goal, speed-major (pair = speed * n + node): time T, terrain D,
        weighted edge cost W, tick count and per-tick drives (compiled;
        :meth:`profiles_reference` is the plain one).

        ``changed`` lists the cells whose belief changed since the last call (found by
        comparing the whole map when not given)."""
        changed = self._refresh_rates(terrain, changed)
        te, rate, drive_rate = self._te, self._rate, self._drive_rate
        w, h, obstacle = self.grid.width, self.grid.height, self.grid.obstacle
        targets = self._node_index(nodes)
        self._stamp += 1  # this replan's entries of the next-hop memo
        t0 = time.perf_counter()
        if self._incremental is not None:
            dist = self._incremental.update(te, rate, changed, s, targets)
        else:  # the search leaves the next hops of the nodes it settles in the memo
            dist = gridfield.dijkstra_hops(w, h, te, obstacle, rate, self.quantum,
                                           self.goal_index, Q_INF, targets, self._memo,
                                           np.int32(self._stamp))
        self._field_s = time.perf_counter() - t0
        self.last_fields = (dist, rate)
        first_len, first_te, first_drive, first_weight = self._first_pieces(tr, terrain)
        T, D, n_ticks, drives = gridfield.plan_profiles(
            dist, w, h, te, obstacle, rate, drive_rate, self.quantum, Q_INF, self.speeds,
            targets, first_len, first_te, first_drive, float(phase), float(partial), self.dt,
            self._memo, self._tails, self._stack, np.int32(self._stamp))
        # W; where s' cannot reach the goal (dist Q_INF) T is +inf and the pair is not scored
        weight = first_weight + dist[:, targets] * (1.0 / self.quantum)
        return PlanProfiles(T, D, weight.reshape(-1), n_ticks, drives)

    def profiles_field_dstar(self, nodes: np.ndarray, tr, terrain: np.ndarray, phase: float,
                             partial: float, changed: np.ndarray | None = None) -> PlanProfiles:
        """:meth:`profiles` with the Field D* field and its any-angle paths from each s' (the
        ``planner.cost_to_go = "field_dstar"`` option; the plain field with ``field="reference"``).
        With ``field="incremental"`` (the default on large maps) the field is repaired where the
        sweep changed the belief (LPA*), else computed from scratch."""
        assert self.rates is not None, "prepare() comes first"
        if self.field == "reference":
            te = terrain.ravel()
            rate, drive_rate = self.rates.rates(te)
        else:
            cells = self._refresh_rates(terrain, changed)
            te, rate, drive_rate = self._te, self._rate, self._drive_rate
        w, h, obstacle = self.grid.width, self.grid.height, self.grid.obstacle
        t0 = time.perf_counter()
        if self._field_repair is not None:  # repaired where the sweep changed the belief
            self._cc[:, cells] = np.where(te[cells] >= obstacle, np.inf, rate[:, cells])
            g = self._field_repair.update(self._cc, cells)
        else:
            build = field_dstar_reference if self.field == "reference" else field_dstar
            g = build(w, h, te, obstacle, rate, self.goal_index)
        self._field_s = time.perf_counter() - t0
        self.last_fields = (g, rate)
        first_len, first_te, first_drive, first_weight = self._first_pieces(tr, terrain)
        targets = self._node_index(nodes)
        T, D, n_ticks, drives = fieldstar_profiles(
            g, w, h, te, obstacle, rate, drive_rate, self.speeds, targets, first_len, first_te,
            first_drive, float(phase), float(partial), self.dt, goal=self.goal_index)
        weight = first_weight + g[:, targets]
        return PlanProfiles(T, D, weight.reshape(-1), n_ticks, drives)

    @property
    def graph(self) -> CornerGraph:
        """The explicit corner graph (built on first use; only the reference path needs it)."""
        if self._graph is None:
            self._graph = CornerGraph(self.grid.width, self.grid.height)
        self._graph.quantum = self.quantum
        return self._graph

    def _node_index(self, nodes: np.ndarray) -> np.ndarray:
        return (nodes[:, 1] * (self.grid.width + 1) + nodes[:, 0]).astype(np.int64)

    def _first_pieces(self, tr, terrain: np.ndarray):
        """Pieces of the segments s -> s': lengths, terrains and per-speed drives (S, n, m), and
        the segments' weights (S, n).

        Compiled from the cells' rates (the rates must be fresh); with ``field="reference"``
        the plain numpy version from the fault model's ``drive`` and the cost function."""
        if self.field == "reference":
            return self._first_pieces_reference(tr, terrain)
        te, drive, weight = first_pieces(tr.length, tr.cell_a, tr.cell_b, terrain.reshape(-1),
                                         self._drive_rate, self._rate)
        return tr.length, te, drive, weight

    def _first_pieces_reference(self, tr, terrain: np.ndarray):
        return plain.first_pieces(self, tr, terrain)

    def profiles_reference(self, nodes: np.ndarray, tr, terrain: np.ndarray, phase: float,
                           partial: float) -> PlanProfiles:
        """Plain numpy/scipy version of :meth:`profiles`: same layout, same numbers."""
        return PlanProfiles(*plain.profiles(self, nodes, tr, terrain, phase, partial))
