"""Cost-to-go fields from the goal over the belief map (SPEC 2.4 step 3, 2.6).

One field per speed: shortest distances from the goal on the 8-connected corner graph, whose
edges run through a cell (diagonals) or along the shared edge of two cells (taking the smaller
terrain), weighted by the cost function's edge weights.  Edges through or beside believed
obstacles are absent.

The field is *canonical*: edge weights are quantised to integers (units of 1/q, q a power of two
fixed per mission, :func:`quantum_for`), so distances are exact whatever order an algorithm
relaxes edges in, and the path from a node to the goal
always steps to the neighbour m minimising w(n, m) + g(m), ties going to the lowest node index.
Any correct shortest-path algorithm - Dijkstra from scratch, an incremental repair - therefore
yields the same paths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from missionsim.world.geometry import load
from missionsim.world.grid import corner_edges, edge_terrain

#: Edge weights are floored here: scipy's sparse graphs cannot hold an edge of weight zero.
MIN_WEIGHT = 1e-300
#: Path sums of quantised weights stay below this, so float64 holds them exactly too.
EXACT = 2.0 ** 52
#: Quantised weight of a blocked edge (and distance of an unreachable node).
Q_INF = np.int64(2 ** 62)


def quantum_for(max_weight: float, n_nodes: int) -> float:
    """The largest power of two q such that a path through every node, each edge weighing
    ``max_weight``, still sums below 2^52 once quantised to integer units of 1/q."""
    bound = max(float(max_weight), 1e-300) * max(n_nodes, 2)
    return float(2.0 ** math.floor(math.log2(EXACT / bound)))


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


class CellRates:
    """Weight and drive per unit length of driving on a terrain value, at each speed.

    An edge of length l on terrain te weighs l * rate(te) and applies the drive
    l * drive_rate(te): time, terrain cost and damage are all proportional to length at a fixed
    speed.  Evaluated elementwise, so a cell's rates are the same numbers whichever array it is
    computed in.
    """

    def __init__(self, speeds, cost_fn, fault_model, scales) -> None:
        self.speeds = np.asarray(speeds, dtype=float)
        self.cost_fn = cost_fn
        self.fault_model = fault_model
        self.scales = scales

    def rates(self, terrain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rate, drive_rate), each (S, n), for a flat array of n terrain values."""
        te = np.asarray(terrain, dtype=float)[None, :]
        v = self.speeds[:, None]
        duration = 1.0 / v
        loads = load(te, v)
        drive = self.fault_model.drive(loads, duration)
        damage = self.fault_model.proxy(loads, duration)
        rate = self.cost_fn.edge_weight(1.0, te, duration, damage, self.scales)
        rate = np.maximum(np.broadcast_to(rate, (v.size, te.size)), MIN_WEIGHT)
        return np.ascontiguousarray(rate), np.ascontiguousarray(np.broadcast_to(drive, rate.shape))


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

    def edge_weights(self, terrain: np.ndarray, obstacle: float, speeds, cost_fn, fault_model,
                     scales) -> EdgeCosts:
        """Per-speed edge quantities over a (H, W) belief terrain (SPEC 2.6): each edge's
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

    def fields(self, terrain: np.ndarray, obstacle: float, goal: int, speeds, cost_fn,
               fault_model, scales) -> list[Field]:
        """The canonical fields, one per speed, by scipy's Dijkstra (the reference of
        :meth:`solve`); ``cost`` in weight units, ``next_hop`` by the canonical rule."""
        costs = self.edge_weights(terrain, obstacle, speeds, cost_fn, fault_model, scales)
        out = []
        for q in costs.qweight:
            dist = self.reference_distances(q, goal)
            cost = np.where(dist < Q_INF, dist.astype(float) / self.quantum, np.inf)
            out.append(Field(cost=cost, next_hop=self.canonical_next_hop(dist, q)))
        return out

    def reference_distances(self, qweight: np.ndarray, goal: int) -> np.ndarray:
        """Exact integer distances to the goal by scipy's Dijkstra (integers below 2^53 are
        exact in float64)."""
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
