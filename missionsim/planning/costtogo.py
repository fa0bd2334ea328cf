"""Cost-to-go fields from the goal over the belief map (SPEC 2.4 step 3, 2.6).

One field per speed: Dijkstra from the goal on the 8-connected corner graph, whose edges run
through a cell (diagonals) or along the shared edge of two cells (taking the smaller terrain),
weighted by the cost function's edge weights.  Edges through or beside believed obstacles are
absent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from missionsim.planning.kernels import dijkstra_many
from missionsim.world.geometry import load
from missionsim.world.grid import corner_edges, edge_terrain

#: Edge weights are floored here: scipy's sparse graphs cannot hold an edge of weight zero.
MIN_WEIGHT = 1e-300


@dataclass(frozen=True)
class EdgeCosts:
    """Edge quantities of the corner graph at each speed: ``terrain`` (E,) (0 where blocked),
    ``blocked`` (E,), and per speed (S, E) the fault model's ``drive`` and the cost ``weight``
    (+inf where blocked)."""

    terrain: np.ndarray
    blocked: np.ndarray
    drive: np.ndarray
    weight: np.ndarray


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
        rows = np.concatenate([self.u, self.v])
        cols = np.concatenate([self.v, self.u])
        self._csr_edge = np.concatenate([ids, ids])
        order = np.lexsort((cols, rows))
        self._csr_edge = self._csr_edge[order]
        self._csr = csr_matrix((np.ones(rows.size), (rows[order], cols[order])),
                               shape=(self.n_nodes, self.n_nodes))
        self._csr.sort_indices()
        assert self._csr.nnz == rows.size

    def edges_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Edge ids joining neighbouring nodes a[k] and b[k]."""
        n1 = self.width + 1
        d = (b // n1 - a // n1 + 1) * 3 + (b % n1 - a % n1 + 1)
        return self.edge_id[a, d]

    def edge_weights(self, terrain: np.ndarray, obstacle: float, speeds, cost_fn, fault_model,
                     scales) -> EdgeCosts:
        """Per-speed edge quantities over a (H, W) belief terrain (SPEC 2.6)."""
        te = edge_terrain(terrain.ravel(), self.cell_a, self.cell_b)
        blocked = te >= obstacle
        te = np.where(blocked, 0.0, te)
        v = np.asarray(speeds, dtype=float)[:, None]
        duration = self.length[None, :] / v
        loads = load(te[None, :], v)
        drive = fault_model.drive(loads, duration)
        damage = fault_model.proxy(loads, duration)
        w = np.maximum(cost_fn.edge_weight(self.length[None, :], te[None, :], duration, damage,
                                           scales), MIN_WEIGHT)
        w[:, blocked] = np.inf
        return EdgeCosts(terrain=te, blocked=blocked, drive=drive, weight=w)

    def fields(self, terrain: np.ndarray, obstacle: float, goal: int, speeds, cost_fn,
               fault_model, scales) -> list[Field]:
        """Dijkstra from the goal, one field per speed (scipy; the reference of :meth:`solve`)."""
        costs = self.edge_weights(terrain, obstacle, speeds, cost_fn, fault_model, scales)
        out = []
        for w in costs.weight:
            self._csr.data[:] = w[self._csr_edge]
            cost, pred = dijkstra(self._csr, directed=True, indices=goal, return_predecessors=True)
            out.append(Field(cost=cost, next_hop=np.where(pred < 0, -1, pred).astype(np.int64)))
        return out

    def solve(self, weight: np.ndarray, goal: int) -> tuple[np.ndarray, np.ndarray]:
        """Compiled Dijkstra from the goal under each row of ``weight`` (S, E): (cost, next_hop)."""
        return dijkstra_many(self._csr.indptr, self._csr.indices,
                             np.ascontiguousarray(weight[:, self._csr_edge]), goal)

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
