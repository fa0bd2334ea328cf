"""One receding-horizon step of the prognosis-enhanced planner (docs/reference.md §2.4; paper
sections III, V).

At position s, with the belief already updated by the sensor sweep:

1. candidates s': window nodes that s reaches by one straight segment entering no observed
   obstacle (:mod:`~missionsim.planning.window`);
2. one cost-to-go field per speed from the goal over the belief map (the strategy of
   :mod:`~missionsim.planning.fields` the planner picked);
3. every pair (s', v) scored exactly along the whole plan s -> s' -> goal driven at v: time T,
   terrain D (:mod:`~missionsim.planning.profiles`) and, from the prognoser, FVaR_alpha P and
   the RUL at the end of the mission (when the prognosis term is not scored and a bound
   proves every plan feasible, only the winner's plan is binned and predicted:
   :mod:`~missionsim.planning.pruning`, the same decision and numbers);
4. feasible pairs (P < critical) compete (:mod:`~missionsim.planning.selection`); T, D, P are
   min-max normalised and J is the cost function's weighted sum; ties go to the plan with the
   least total weighted edge cost (the field's own numbers), then to the earlier speed, then to
   the lower node index.  When no pair is feasible, ``planner.when_infeasible`` decides:
   "accomplish" (the default) takes the pair with the least predicted remaining plan length at
   failure, max(0, length - v RUL), ties to J; "survive" the pair with the least prognosis term
   P (most life kept), ties to the remaining length, then J; "least_cost" lets every pair
   compete on J;
5. the vehicle executes s -> s' only up to s'', where the segment leaves the implementation
   area (:mod:`~missionsim.planning.execution`).
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from missionsim.health.protocols import PrognosisTerm, implements
from missionsim.planning.costs import Scales
from missionsim.planning.execution import exit_point
from missionsim.planning.fields.base import CostToGo, FieldSpec
from missionsim.planning.fields.corner_graph import quantum_for
from missionsim.planning.profiles import FirstPieces, PlanProfiles
from missionsim.planning.rates import CellArrays, CellRates
from missionsim.planning.selection import choose, remaining_at_failure
from missionsim.planning.uncertainty import (
    CalibrationTable,
    ConformalCalibration,
    PointBelief,
    Replan,
    SampledTerrain,
)
from missionsim.planning.window import CompiledWindow
from missionsim.planning.window_reference import ReferenceWindow
from missionsim.world.geometry import Traversal, load
from missionsim.world.grid import Grid

#: The ``field=`` keyword: the cost-to-go *algorithm*.  "incremental" repairs the field where
#: the sweep changed the belief (D* Lite on the corner graph, LPA* for Field D*); "dijkstra"
#: computes it from scratch; "auto" is "incremental" on corner graphs of more than
#: AUTO_INCREMENTAL nodes and "dijkstra" otherwise.  All give identical plans.  "reference"
#: runs the plain numpy/scipy version of every planning kernel instead (slow; the oracle that
#: the compiled path is tested against).
FIELDS = ("auto", "incremental", "dijkstra", "reference")
AUTO_INCREMENTAL = 4096
#: Whether a planner whose components are the built-in ones takes the fast path of
#: :mod:`missionsim.planning.fused` (tests set it False to run the general path)
FUSED = True
#: The strategy of each (``planner.cost_to_go`` graph, ``field=`` algorithm), as
#: ``module:class`` in :mod:`missionsim.planning.fields`: a planner imports the one it uses
#: (:func:`strategy_class`; each module's compiled kernels cost import time).
STRATEGIES: dict[tuple[str, str], str] = {
    ("corner", "dijkstra"): "corner_dijkstra:CornerDijkstra",
    ("corner", "incremental"): "dstar_lite:CornerDStarLite",
    ("corner", "reference"): "reference:CornerReference",
    ("field_dstar", "dijkstra"): "field_dstar:FieldDStar",
    ("field_dstar", "incremental"): "field_dstar_repair:FieldDStarRepair",
    ("field_dstar", "reference"): "reference:FieldDStarReference",
}


def strategy_class(graph: str, field: str) -> type[CostToGo]:
    """The cost-to-go strategy class of ``(graph, field)`` (:data:`STRATEGIES`), imported."""
    module, _, name = STRATEGIES[graph, field].partition(":")
    return getattr(importlib.import_module(f"missionsim.planning.fields.{module}"), name)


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
    mode: str = "feasible"            # one of selection.MODES
    plan_fault_mean: float = float("nan")  # predicted mean fault at the end of the plan
    plan_fault_var: float = float("nan")   # and its variance
    estimate_mean: float = float("nan")    # the prognoser's fault estimate at the replan
    #: the chosen plan's equally weighted draws of its end fault (``Prediction.samples``), or
    #: None for a Gaussian prediction: what its calibration needs (not written to plans.parquet)
    plan_samples: np.ndarray | None = None


class Fields(NamedTuple):
    """Step 2 of a replan (:meth:`Planner.fields`): the cost-to-go field ``dist`` (S, N), the
    belief's ``cells`` (of which ``changed`` changed since the last replan; None from the plain
    window, which computes every cell), the first ``pieces`` s -> s' and the candidates' node
    indices ``targets``."""

    dist: np.ndarray
    cells: CellArrays
    changed: np.ndarray | None
    pieces: FirstPieces
    targets: np.ndarray


class Planner:
    """The receding-horizon planner of one mission.

    Two settings pick how the cost-to-go field is computed:

    - the *graph*, ``scenario.planner.cost_to_go``: "corner" (the 8-connected corner graph,
      paths along grid edges and diagonals) or "field_dstar" (Field D*'s interpolated field,
      any-angle paths); it changes the plans;
    - the *algorithm*, the ``field=`` keyword (:data:`FIELDS`): "incremental", "dijkstra",
      "auto" or "reference"; it never changes a decision.

    ``__init__`` picks one strategy object for the pair (:data:`STRATEGIES`; the Field D*
    repair never beat recomputing, so "auto" recomputes Field D*, docs/design.md) and the
    compiled or plain candidate window that goes with it; :meth:`step` calls them.
    """

    def __init__(self, grid: Grid, scenario: Any, fault_model: Any, prognoser: Any, cost_fn: Any,
                 field: str = "auto", rng: np.random.Generator | None = None,
                 calibration: CalibrationTable | None = None) -> None:
        if field not in FIELDS:
            raise ValueError(f"field must be one of {FIELDS}, got {field!r}")
        graph = scenario.planner.cost_to_go
        if field == "auto":
            big = (grid.width + 1) * (grid.height + 1) > AUTO_INCREMENTAL
            field = "incremental" if big and graph == "corner" else "dijkstra"
        #: the algorithm (``field=``, "auto" resolved) and the graph (``planner.cost_to_go``)
        self.field = field
        self.graph = graph
        self.grid = grid
        self.fault_model = fault_model
        self.prognoser = prognoser
        self.cost_fn = cost_fn
        #: the cost function's own prognosis term P (e.g. CVaR), or None for FVaR_alpha
        self._prognosis_term = (cost_fn.prognosis_term if implements(cost_fn, PrognosisTerm)
                                else None)
        self.speeds = np.asarray(scenario.vehicle.speeds, dtype=float)
        self.speed_list: list[float] = self.speeds.tolist()
        self.sensor_range = float(scenario.vehicle.sensor_range)
        self.dt = float(scenario.health.dt)
        self.when_infeasible = scenario.planner.when_infeasible
        self.goal = (int(scenario.vehicle.goal[0]), int(scenario.vehicle.goal[1]))
        self.start = (int(scenario.vehicle.start[0]), int(scenario.vehicle.start[1]))
        self.goal_index = grid.node_index(*self.goal)
        spec = FieldSpec(grid.width, grid.height, float(grid.obstacle), self.goal_index,
                         self.speeds, self.dt, self.sensor_range)
        #: the cost-to-go strategy (:mod:`missionsim.planning.fields`)
        self.strategy: CostToGo = strategy_class(graph, field)(spec)
        #: the candidates, first pieces and cell rates: compiled, or plain with the oracles
        self.window: CompiledWindow | ReferenceWindow = (
            ReferenceWindow(grid.width, grid.height, self.sensor_range)
            if self.strategy.reference else
            CompiledWindow(grid.width, grid.height, self.sensor_range, grid.blocked))
        self.quantum: float | None = None
        self.rates: CellRates | None = None
        self.scales: Scales | None = None
        #: the prognoser's Prediction of every scored pair at the last replan (or, after a pruned
        #: replan, the function that computes it: :attr:`last_prediction`)
        self._prediction: Any = None
        self._outcome: Any = None  # the fast path's outcome of the last replan (its Prediction on demand)
        self.last_fields: tuple[np.ndarray, np.ndarray] | None = None  # (dist, rate)
        #: (wall seconds of each replan, of which the cost-to-go field), in replan order
        self.timing: list[tuple[float, float]] = []
        self._field_s = 0.0
        #: ``prognosis.unseen_terrain`` (:mod:`missionsim.planning.uncertainty`): the sampled
        #: mode draws maps from ``rng``, the conformal one reads the ``calibration`` table
        self.unseen_terrain = scenario.prognosis.unseen_terrain
        self._unseen_args = (rng, calibration, scenario.prognosis)
        self.unseen: PointBelief | SampledTerrain | ConformalCalibration = PointBelief()
        #: this replan's (strategy, field, cells, first pieces, targets), for the unseen modes
        self._replan_inputs: tuple[CostToGo, np.ndarray, Any, Any, np.ndarray] | None = None
        #: the pruned replan (:mod:`missionsim.planning.pruning`) where its proof holds for
        #: these components, else None: every plan is binned and predicted
        from missionsim.planning import pruning  # its kernels on demand

        self.pruning: pruning.Pruning | None = pruning.Pruning.of(self)
        #: steps 3 and 4 in one compiled call when the components are the built-in ones it
        #: computes (:mod:`missionsim.planning.fused`), else None: the general path (a pruned
        #: replan whose bound proves nothing hands its field to it)
        self.fused: Any = None
        if (FUSED and graph == "corner" and not self.strategy.reference
                and self.unseen_terrain == "belief"):
            from missionsim.planning.fused import FusedReplan  # its kernels on demand

            self.fused = FusedReplan.of(self)

    # -- the mission's scales, rates and weight quantum ------------------------------------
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
        self.window.prepare(self.rates)
        self.strategy.prepare(self.rates, self.quantum)
        self.unseen = self._unseen_terrain()

    def _unseen_terrain(self) -> PointBelief | SampledTerrain | ConformalCalibration:
        rng, calibration, prognosis = self._unseen_args
        critical = float(self.fault_model.critical)
        if self.unseen_terrain == "sampled":
            assert self.rates is not None
            if rng is None:
                raise ValueError("unseen_terrain 'sampled' needs the mission's generator (rng=)")
            return SampledTerrain(prognosis.terrain_samples, rng, self.rates, prognosis.risk,
                                  critical)
        if self.unseen_terrain == "conformal":
            if calibration is None:
                raise ValueError("unseen_terrain 'conformal' needs its calibration table "
                                 "(calibration=, missionsim.kernel.conformal)")
            return ConformalCalibration(calibration, self.start, self.goal, prognosis.risk,
                                        critical)
        return PointBelief()

    def _max_edge_weight(self) -> float:
        """An upper bound of any edge weight this mission can meet: the longest edge on terrain
        at the obstacle threshold (unknown cells are believed below it) at the worst speed."""
        te = np.full(self.speeds.size, self.grid.obstacle)
        length = np.full(self.speeds.size, math.sqrt(2.0))
        dur = length / self.speeds
        damage = self.fault_model.proxy(load(te, self.speeds), dur)
        w = self.cost_fn.edge_weight(length, te, dur, damage, self.scales)
        return float(np.max(w))

    # -- the step -------------------------------------------------------------------------
    def step(self, s: tuple[float, float], belief: Any, phase: float, partial_drive: float
             ) -> Decision | None:
        """Plan from s; ``phase`` is the time since the last health tick, ``partial_drive`` the
        drive already applied in the current tick.  None when there is no route.

        Appends (wall seconds of the step, of which the cost-to-go field) to :attr:`timing`."""
        t0 = time.perf_counter()
        self._field_s = 0.0
        try:
            return self._step(s, belief, phase, partial_drive)
        finally:
            self.timing.append((time.perf_counter() - t0, self._field_s))

    def _step(self, s: tuple[float, float], belief: Any, phase: float, partial_drive: float
              ) -> Decision | None:
        if self.scales is None:
            self.prepare(belief.terrain)
        # 1. the candidates s'
        nodes, tr = self.candidates(s, belief)
        if nodes.shape[0] == 0 or tr is None:
            return None
        self._outcome = None
        # 2. and 3. the cost-to-go fields, and every plan s -> s' -> goal along them
        if self.pruning is not None:  # the winner alone when a bound proves every plan feasible
            plans = self.pruning.step(self, s, nodes, tr, belief, phase, partial_drive)
            if not isinstance(plans, PlanProfiles):
                return plans
        elif self.fused is not None:  # steps 2 to 4 in one compiled call
            return self._fused_step(s, nodes, tr, belief, phase, partial_drive)
        else:
            plans = self.profiles(s, nodes, tr, belief.terrain, phase, partial_drive,
                                  belief.changed)
        T, D, W, n_ticks, drives = plans
        scored = np.flatnonzero(np.isfinite(T))
        if scored.size == 0:
            return None
        if scored.size < T.size:  # some s' cannot reach the goal on the belief
            T, D, W = T[scored], D[scored], W[scored]
            n_ticks, drives = n_ticks[scored], drives[scored]
        # 3. the prognosis of every plan (over the unseen terrain as the scenario says)
        if self.unseen_terrain == "belief":
            pred = self.prognoser.predict(drives, n_ticks)
        else:
            assert self._replan_inputs is not None
            if self.strategy.reference:
                raise ValueError(f"unseen_terrain {self.unseen_terrain!r} runs the compiled "
                                 "strategies only, not field='reference'")
            strategy, dist, cells, pieces, targets = self._replan_inputs
            replan = Replan(strategy, dist, cells, pieces, targets, float(phase),
                            float(partial_drive), scored, s, belief, float(self.prognoser.mean))
            pred = self.unseen.predict(self.prognoser, drives, n_ticks, replan)
        self._prediction = pred
        P = pred.fvar if self._prognosis_term is None else self._prognosis_term(pred)
        feasible = self.cost_fn.feasible(pred, self.fault_model.critical)
        # 4. the feasible pairs compete on J
        win, first, J, n_feasible, mode = choose(T, D, W, P, feasible, self.cost_fn,
                                                 self.when_infeasible, pred, self.speeds,
                                                 scored, nodes.shape[0], phase, self.dt)
        # 5. drive towards the winner up to where the segment leaves the implementation area
        return self.decision(s, nodes, scored, win, first, J, n_feasible, mode, T, D, pred, win,
                             phase)

    def decision(self, s: tuple[float, float], nodes: np.ndarray, scored: np.ndarray, win: int,
                 first: int, J: np.ndarray, n_feasible: int, mode: str, T: np.ndarray,
                 D: np.ndarray, pred: Any, row: int, phase: float) -> Decision:
        """The :class:`Decision` of a replan won by scored pair ``win`` (``first`` among the
        competing ones, whose costs are ``J``), its prediction row ``row`` of ``pred``."""
        speed_index, node = divmod(int(scored[win]), nodes.shape[0])
        target = (float(nodes[node, 0]), float(nodes[node, 1]))
        censored = bool(pred.censored[row])
        rul = T[win] if censored else float(pred.rul_ticks[row] * self.dt - phase)
        cens_frac = (float(pred.censored_fraction[row]) if pred.censored_fraction is not None
                     else float("nan"))
        return Decision(
            target=target,
            execute_to=exit_point(s, target),
            speed=float(self.speeds[speed_index]),
            speed_index=speed_index,
            cost=float(J[first]),
            plan_time=float(T[win]),
            plan_terrain=float(D[win]),
            plan_fvar=float(pred.fvar[row]),
            plan_rul=float(rul),
            plan_rul_censored=censored,
            candidates=int(T.size),
            feasible=n_feasible,
            plan_rul_censored_fraction=cens_frac,
            mode=mode,
            plan_fault_mean=float(pred.mean[row]),
            plan_fault_var=float(pred.var[row]),
            estimate_mean=float(self.prognoser.mean),
            plan_samples=_row_of(getattr(pred, "samples", None), row),
        )

    def _fused_step(self, s: tuple[float, float], nodes: np.ndarray, tr: Traversal, belief: Any,
                    phase: float, partial: float, fields: Fields | None = None
                    ) -> Decision | None:
        """Steps 2 to 4 with the fast path (:mod:`missionsim.planning.fused`): the field (or the
        ``fields`` a pruned replan already made), then one compiled call for the plans, their
        prediction and the winner."""
        from missionsim.planning.fused import BAD_COST, NO_ROUTE, node_indices

        if fields is None:
            cells, changed = self.window.cells(belief.terrain, belief.changed)
            targets = node_indices(nodes, self.grid.width)
            t0 = time.perf_counter()
            dist = self.strategy.distances(cells, changed, s, targets)
            self._field_s = time.perf_counter() - t0
            self.last_fields = (dist, cells.rate)
        else:
            cells, targets, dist = fields.cells, fields.targets, fields.dist
        out = self.fused(self.strategy, dist, cells, tr, targets, belief.terrain, s, phase,
                         partial)
        self._prediction, self._outcome = None, out
        if out.status == NO_ROUTE:
            return None
        if out.status == BAD_COST:
            raise ValueError(f"cost function {self.cost_fn.name!r} gave a non-finite cost J "
                             f"({float(out.J.min())}) to the pairs of a replan")
        speed_index, node = divmod(out.pair, nodes.shape[0])
        target = (float(nodes[node, 0]), float(nodes[node, 1]))
        censored = out.rul < 0
        n_feasible = out.n_feasible
        return Decision(
            target=target,
            execute_to=exit_point(s, target),
            speed=self.speed_list[speed_index],
            speed_index=speed_index,
            cost=out.cost,
            plan_time=out.time,
            plan_terrain=out.terrain,
            plan_fvar=out.fvar,
            plan_rul=out.time if censored else out.rul * self.dt - phase,
            plan_rul_censored=censored,
            candidates=out.T.size,
            feasible=n_feasible,
            plan_rul_censored_fraction=out.censored_fraction,
            mode="feasible" if n_feasible else self.when_infeasible,
            plan_fault_mean=out.mean,
            plan_fault_var=out.var,
            estimate_mean=float(self.prognoser.mean),
        )

    @property
    def last_prediction(self) -> Any:
        """The prognoser's :class:`~missionsim.contracts.Prediction` of every scored pair at the
        last replan (after a pruned replan or the fast path, computed when first read)."""
        if callable(self._prediction):
            self._prediction = self._prediction()
        if self._prediction is None and self._outcome is not None and self._outcome.T.size:
            from missionsim.health.ekf import gaussian_prediction

            out = self._outcome
            self._prediction = gaussian_prediction(out.means, out.vars, out.ruls,
                                                   float(self.prognoser.z_alpha),
                                                   float(self.fault_model.critical))
        return self._prediction

    def candidates(self, s: tuple[float, float], belief: Any
                   ) -> tuple[np.ndarray, Traversal | None]:
        """Window nodes reachable from s by one straight segment entering no observed obstacle.

        Returns the node coordinates (n, 2), sorted by node index, and their traversals
        (:meth:`CompiledWindow.candidates <missionsim.planning.window.CompiledWindow.candidates>`,
        or the plain version with ``field="reference"``)."""
        return self.window.candidates(s, belief)

    def profiles(self, s: tuple[float, float], nodes: np.ndarray, tr: Traversal,
                 terrain: np.ndarray, phase: float, partial: float,
                 changed: np.ndarray | None = None) -> PlanProfiles:
        """Every plan s -> s' -> goal, speed-major (pair = speed * n + node), through the
        strategy: the cost-to-go field (its wall time is recorded), then time T, terrain D,
        weighted edge cost W, tick count and per-tick drives along it.

        ``changed`` lists the cells whose belief changed since the last call (found by
        comparing the whole map when not given)."""
        f = self.fields(s, nodes, tr, terrain, changed)
        return self.strategy.profiles(f.dist, f.cells, f.pieces, f.targets, float(phase),
                                      float(partial))

    def fields(self, s: tuple[float, float], nodes: np.ndarray, tr: Traversal,
               terrain: np.ndarray, changed: np.ndarray | None = None) -> Fields:
        """Step 2 of a replan: the cells' rates (refreshed where the belief ``changed``), the
        cost-to-go field through the strategy (its wall time is recorded) and the first pieces
        s -> s' of the candidates ``nodes`` (traversals ``tr``)."""
        cells, changed = self.window.cells(terrain, changed)
        targets = self.node_index(nodes)
        t0 = time.perf_counter()
        dist = self.strategy.distances(cells, changed, s, targets)
        self._field_s = time.perf_counter() - t0
        self.last_fields = (dist, cells.rate)
        pieces = self.window.first_pieces(tr, terrain, cells)
        self._replan_inputs = (self.strategy, dist, cells, pieces, targets)
        return Fields(dist, cells, changed, pieces, targets)

    def remaining_at_failure(self, T: np.ndarray, speeds: np.ndarray, pred: Any,
                             phase: float) -> np.ndarray:
        """:func:`missionsim.planning.selection.remaining_at_failure` at this mission's tick."""
        return remaining_at_failure(T, speeds, pred, phase, self.dt)

    def node_index(self, nodes: np.ndarray) -> np.ndarray:
        """Node indices y (W + 1) + x of node coordinates (n, 2)."""
        return (nodes[:, 1] * (self.grid.width + 1) + nodes[:, 0]).astype(np.int64)


def _row_of(samples: np.ndarray | None, win: int) -> np.ndarray | None:
    """Row ``win`` of a prediction's draws as an array of its own (so the draws of every other
    plan are freed with the prediction), or None."""
    return None if samples is None else np.array(samples[win], dtype=float)
