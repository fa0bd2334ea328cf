"""The plain numpy/scipy cost-to-go oracles (``field="reference"``): the explicit corner graph
with scipy's Dijkstra, and the pure-Python Field D* field.

The corner graph (docs/reference.md §2.4 step 3, §2.6): shortest distances from the goal on
the 8-connected corner graph, whose edges run through a cell (diagonals) or along the shared
edge of two cells (taking the smaller terrain), weighted by the cost function's edge weights;
edges through or beside believed obstacles are absent.  :class:`CornerGraph` holds the edges
explicitly, quantises their weights as the compiled kernels do
(:mod:`missionsim.planning.fields.corner_graph`) and solves with scipy, so the two agree to
the last integer unit.  The strategies here are what the compiled ones are tested against.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from missionsim.planning.costs import Scales
from missionsim.planning.fields.base import CostToGo, FieldSpec
from missionsim.planning.fields.corner_graph import EXACT, Q_INF, quantum_for
from missionsim.planning.fields.field_dstar import FieldDStar, field_dstar_reference
from missionsim.planning.profiles import FirstPieces, PlanProfiles, tick_drives_reference
from missionsim.planning.rates import CellArrays, CellRates
from missionsim.world.geometry import load
from missionsim.world.grid import corner_edges, edge_terrain


@dataclass(frozen=True)
class EdgeCosts:
    """Edge quantities of the corner graph at each speed: ``terrain`` (E,) (0 where blocked),
    ``blocked`` (E,), and per speed (S, E) the fault model's ``drive``, the cost ``weight``
    (+inf where blocked) and its quantised integer form ``qweight`` (:data:`Q_INF` where
    blocked)."""

    terrain: np.ndarray
    blocked: np.ndarray
    drive: np.ndarray
    weight: np.ndarray
    qweight: np.ndarray


@dataclass(frozen=True)
class Field:
    """A goal-rooted field at one speed: ``cost[n]`` to go from node n, ``next_hop[n]`` toward
    the goal (-1 at the goal and at unreachable nodes)."""

    cost: np.ndarray
    next_hop: np.ndarray


class CornerGraph:
    """The 8-connected corner graph of a W x H grid, with an edge lookup by direction."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.n_nodes = (width + 1) * (height + 1)
        self.u, self.v, self.length, self.cell_a, self.cell_b = corner_edges(width, height)
        # edge id from node n in direction (dx, dy): edge_id[n, (dy + 1) * 3 + (dx + 1)]
        self.edge_id = np.full((self.n_nodes, 9), -1, dtype=np.int64)
        n1 = width + 1
        ux, uy = self.u % n1, self.u // n1
        vx, vy = self.v % n1, self.v // n1
        ids = np.arange(self.u.size)
        self.edge_id[self.u, (vy - uy + 1) * 3 + (vx - ux + 1)] = ids
        self.edge_id[self.v, (uy - vy + 1) * 3 + (ux - vx + 1)] = ids
        # one directed CSR matrix holding both directions of every edge; only its data changes
        from scipy.sparse import csr_matrix  # the reference only: scipy.sparse on demand

        rows = np.concatenate([self.u, self.v])
        cols = np.concatenate([self.v, self.u])
        self._csr_edge = np.concatenate([ids, ids])
        order = np.lexsort((cols, rows))
        self._csr_edge = self._csr_edge[order]
        self._csr = csr_matrix((np.ones(rows.size), (rows[order], cols[order])),
                               shape=(self.n_nodes, self.n_nodes))
        self._csr.sort_indices()
        assert self._csr.nnz == rows.size
        #: integer units per unit of weight; None: chosen from the first weights quantised
        self.quantum: float | None = None

    def edges_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Edge ids joining neighbouring nodes a[k] and b[k]."""
        n1 = self.width + 1
        d = (b // n1 - a // n1 + 1) * 3 + (b % n1 - a % n1 + 1)
        return self.edge_id[a, d]

    def edge_weights(self, terrain: np.ndarray, obstacle: float, speeds: np.ndarray,
                     cost_fn: Any, fault_model: Any, scales: Scales) -> EdgeCosts:
        """Per-speed edge quantities over a (H, W) belief terrain (docs/reference.md §2.6): each edge's
        weight and drive are its length times the rates of its terrain (:class:`CellRates`)."""
        te = edge_terrain(terrain.ravel(), self.cell_a, self.cell_b)
        blocked = te >= obstacle
        te = np.where(blocked, 0.0, te)
        rate, drive_rate = CellRates(speeds, cost_fn, fault_model, scales).rates(te)
        w = self.length[None, :] * rate
        drive = self.length[None, :] * drive_rate
        w[:, blocked] = np.inf
        finite = w[:, ~blocked]
        if self.quantum is None:
            self.quantum = quantum_for(float(finite.max()) if finite.size else 1.0, self.n_nodes)
        if finite.size and float(finite.max()) * self.quantum * self.n_nodes > EXACT:
            raise ValueError("edge weight beyond the range fixed for this mission's field")
        q = np.maximum(np.rint(np.where(blocked, 0.0, w) * self.quantum), 1.0).astype(np.int64)
        q[:, blocked] = Q_INF
        return EdgeCosts(terrain=te, blocked=blocked, drive=drive, weight=w, qweight=q)

    def fields(self, terrain: np.ndarray, obstacle: float, goal: int, speeds: np.ndarray,
               cost_fn: Any, fault_model: Any, scales: Scales) -> list[Field]:
        """The canonical fields, one per speed, by scipy's Dijkstra; ``cost`` in weight units,
        ``next_hop`` by the canonical rule."""
        return self.fields_and_distances(terrain, obstacle, goal, speeds, cost_fn, fault_model,
                                         scales)[0]

    def fields_and_distances(self, terrain: np.ndarray, obstacle: float, goal: int,
                             speeds: np.ndarray, cost_fn: Any, fault_model: Any,
                             scales: Scales) -> tuple[list[Field], np.ndarray]:
        """:meth:`fields`, and the exact integer distances (S, N) they come from."""
        costs = self.edge_weights(terrain, obstacle, speeds, cost_fn, fault_model, scales)
        out, dists = [], []
        for q in costs.qweight:
            dist = self.reference_distances(q, goal)
            cost = np.where(dist < Q_INF, dist.astype(float) / self.quantum, np.inf)
            out.append(Field(cost=cost, next_hop=self.canonical_next_hop(dist, q)))
            dists.append(dist)
        return out, np.stack(dists)

    def reference_distances(self, qweight: np.ndarray, goal: int) -> np.ndarray:
        """Exact integer distances to the goal by scipy's Dijkstra (integers below 2^53 are
        exact in float64)."""
        from scipy.sparse.csgraph import dijkstra

        data = qweight[self._csr_edge].astype(float)
        data[data >= float(Q_INF)] = np.inf
        self._csr.data[:] = data
        dist = dijkstra(self._csr, directed=True, indices=goal)
        assert not np.any(np.isfinite(dist) & (dist >= 2.0 ** 53))
        return np.where(np.isfinite(dist), dist, float(Q_INF)).astype(np.int64)

    def canonical_next_hop(self, dist: np.ndarray, qweight: np.ndarray) -> np.ndarray:
        """next_hop[n] = argmin_m w(n, m) + g(m), ties to the lowest m; -1 at the goal and at
        unreachable nodes."""
        indptr, indices = self._csr.indptr, self._csr.indices
        w = qweight[self._csr_edge]
        reach = (w < Q_INF) & (dist[indices] < Q_INF)
        vals = np.where(reach, w + np.where(reach, dist[indices], 0), Q_INF)
        best = np.minimum.reduceat(vals, indptr[:-1])
        row = np.repeat(np.arange(self.n_nodes), np.diff(indptr))
        hit = np.flatnonzero(vals == best[row])
        rows, first = np.unique(row[hit], return_index=True)  # CSR columns ascend: lowest m
        nxt = np.full(self.n_nodes, -1, dtype=np.int64)
        nxt[rows] = indices[hit[first]]
        nxt[(dist >= Q_INF) | (dist == 0) | (best >= Q_INF)] = -1
        return nxt

    def paths(self, field: Field, starts: np.ndarray) -> np.ndarray:
        """Node sequences from each start to the goal, padded with -1: shape (n, longest + 1)."""
        nodes = [np.asarray(starts, dtype=np.int64)]
        cur = nodes[0]
        while True:
            nxt = np.where(cur >= 0, field.next_hop[np.maximum(cur, 0)], -1)
            if not (nxt >= 0).any():
                break
            nodes.append(nxt)
            cur = nxt
        return np.stack(nodes, axis=1)


class CornerReference(CostToGo):
    """The corner-graph field by scipy's Dijkstra on the explicit graph, and the plans along
    its canonical next hops in numpy: the oracle of :class:`~missionsim.planning.fields.
    corner_dijkstra.CornerDijkstra` and :class:`~missionsim.planning.fields.dstar_lite.
    CornerDStarLite`."""

    graph = "corner"
    reference = True

    def __init__(self, spec: FieldSpec) -> None:
        super().__init__(spec)
        self.corner_graph = CornerGraph(spec.width, spec.height)
        self._fields: list[Field] = []

    def prepare(self, rates: CellRates, quantum: float) -> None:
        super().prepare(rates, quantum)
        self.corner_graph.quantum = quantum

    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        spec, rates = self.spec, self.rates
        assert rates is not None, "prepare() comes first"
        terrain = cells.terrain.reshape(spec.height, spec.width)
        self._fields, dist = self.corner_graph.fields_and_distances(
            terrain, spec.obstacle, spec.goal, spec.speeds, rates.cost_fn, rates.fault_model,
            rates.scales)
        return dist

    def profiles(self, dist: np.ndarray, cells: CellArrays, pieces: FirstPieces,
                 targets: np.ndarray, phase: float, partial: float) -> PlanProfiles:
        assert self.rates is not None, "prepare() comes first"
        return corner_profiles_reference(self.corner_graph, self._fields, cells.terrain,
                                         self.rates.fault_model, self.spec.speeds, self.spec.dt,
                                         targets, pieces, phase, partial)


class FieldDStarReference(FieldDStar):
    """The Field D* field by the pure-Python :func:`~missionsim.planning.fields.field_dstar.
    field_dstar_reference` (the plans are :class:`FieldDStar`'s): the oracle of the compiled
    Field D* strategies."""

    reference = True

    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        spec = self.spec
        return field_dstar_reference(spec.width, spec.height, cells.terrain, spec.obstacle,
                                     cells.rate, spec.goal)


def corner_profiles_reference(graph: CornerGraph, fields: list[Field], terrain: np.ndarray,
                              fault_model: Any, speeds: np.ndarray, dt: float,
                              targets: np.ndarray, pieces: FirstPieces, phase: float,
                              partial: float) -> PlanProfiles:
    """The plans s -> s' -> goal along the canonical next hops of ``fields`` (one per speed),
    in numpy, the drives from the fault model's ``drive``: the layout and the numbers of
    :func:`missionsim.planning.profiles.corner_plan_profiles`, to rounding."""
    first_len, first_te, first_drive, first_weight = pieces
    edge_te = edge_terrain(terrain.ravel(), graph.cell_a, graph.cell_b)
    node_idx = targets
    n = node_idx.size
    S = speeds.size
    T = np.full(S * n, np.inf)
    D = np.full(S * n, np.inf)
    rows = []
    for k, (speed, field) in enumerate(zip(speeds, fields)):
        reach = np.isfinite(field.cost[node_idx])
        if not reach.any():
            continue
        paths = graph.paths(field, node_idx[reach])
        a, b = paths[:, :-1], paths[:, 1:]
        valid = b >= 0
        a_safe = np.maximum(a, 0)
        eid = np.where(valid, graph.edges_between(a_safe, np.where(valid, b, a_safe)), 0)
        e_len = np.where(valid, graph.length[eid], 0.0)
        e_te = np.where(valid, edge_te[eid], 0.0)
        length = np.concatenate([first_len[reach], e_len], axis=1)
        te = np.concatenate([first_te[reach], e_te], axis=1)
        duration = length / speed
        drive = np.where(length > 0, fault_model.drive(load(te, speed), duration), 0.0)
        pairs = k * n + np.flatnonzero(reach)
        T[pairs] = duration.sum(axis=1)
        D[pairs] = (te * length).sum(axis=1)
        rows.append((pairs, duration, drive))
    tail = np.stack([field.cost[node_idx] for field in fields])  # (S, n), +inf: unreachable
    weight = (first_weight + tail).reshape(-1)
    n_ticks = np.zeros(S * n, dtype=np.int64)
    drives = np.zeros((S * n, 1))
    if rows:
        width = max(d.shape[1] for _, d, _ in rows)
        dur = np.concatenate([np.pad(d, ((0, 0), (0, width - d.shape[1]))) for _, d, _ in rows])
        drv = np.concatenate([np.pad(k, ((0, 0), (0, width - k.shape[1]))) for _, _, k in rows])
        tick, counts = tick_drives_reference(dur, drv, phase, partial, dt)
        pairs = np.concatenate([p for p, _, _ in rows])
        drives = np.zeros((S * n, tick.shape[1]))
        drives[pairs] = tick
        n_ticks[pairs] = counts
    return PlanProfiles(T, D, weight, n_ticks, drives)
