"""The interface of a cost-to-go strategy: one algorithm that computes the field from the goal
and the plans along it.

The :class:`~missionsim.planning.step.Planner` picks one strategy in ``__init__`` (from the
``field=`` keyword, the algorithm, and ``planner.cost_to_go``, the graph) and calls it at every
replan: :meth:`CostToGo.distances`, then :meth:`CostToGo.profiles` on what it returned.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from missionsim.planning.profiles import FirstPieces, PlanProfiles
from missionsim.planning.rates import CellArrays, CellRates


class FieldSpec(NamedTuple):
    """What a strategy plans over, fixed for a mission: the grid's ``width`` x ``height`` cells
    and ``obstacle`` threshold, the ``goal`` node index, the vehicle's ``speeds`` (S,), the
    health tick ``dt`` and the ``sensor_range`` (the radius of the candidate window)."""

    width: int
    height: int
    obstacle: float
    goal: int
    speeds: np.ndarray
    dt: float
    sensor_range: float


class CostToGo(ABC):
    """A cost-to-go algorithm over the belief map, one field per speed.

    :meth:`distances` computes the field (exact at least where the plans from ``targets`` read
    it); :meth:`profiles` profiles every plan s -> s' -> goal along it and must follow the
    :meth:`distances` call of the same replan (a strategy may keep what it learnt in between,
    such as next hops).
    """

    #: the graph it plans on, the ``planner.cost_to_go`` value: "corner" or "field_dstar"
    graph: ClassVar[str]
    #: True for the plain numpy/scipy oracles: the planner then also takes its candidates,
    #: first pieces and cell rates from the plain pipeline
    reference: ClassVar[bool] = False

    def __init__(self, spec: FieldSpec) -> None:
        self.spec = spec
        self.rates: CellRates | None = None
        self.quantum: float | None = None

    def prepare(self, rates: CellRates, quantum: float) -> None:
        """Fix the mission's rates and weight quantum (at the first replan)."""
        self.rates = rates
        self.quantum = quantum

    @abstractmethod
    def distances(self, cells: CellArrays, changed: np.ndarray | None,
                  vehicle: tuple[float, float], targets: np.ndarray) -> np.ndarray:
        """The cost-to-go from every node to the goal, (S, N): exact integers (units of
        1 / quantum, unreachable :data:`~missionsim.planning.fields.corner_graph.Q_INF`) on the
        corner graph, floats (+inf unreachable) for Field D*.

        ``cells`` are the belief's terrain and rates, of which the cells ``changed`` changed
        since the last call (None: unknown); the vehicle is at ``vehicle``; ``targets`` are the
        node indices of the candidates s'."""

    @abstractmethod
    def profiles(self, dist: np.ndarray, cells: CellArrays, pieces: FirstPieces,
                 targets: np.ndarray, phase: float, partial: float) -> PlanProfiles:
        """Every plan s -> s' -> goal along the field ``dist`` (this replan's
        :meth:`distances`), speed-major, the segments s -> s' given by ``pieces``; ``phase`` is
        the time since the last health tick, ``partial`` the drive applied in it so far."""
