"""The contract between missionsim and its plugins: the records and protocols that hooks and
components receive, on the ground floor of the package.

What a hook or a component is handed is defined here, and this module imports nothing of
missionsim (only numpy), so that :mod:`missionsim.hookspecs`, the health models, the planner and
a plugin can all name these types without reaching into the kernel that makes them (pytest's
``hookspec.py`` imports only its stable public types the same way).  The old homes re-export
them, so every existing import keeps working: ``missionsim.health.base.Prediction``,
``FaultModel`` and ``Prognoser``; ``missionsim.kernel.records.Tick``, ``Replan`` and
``StepRow``.

- :class:`FaultModel` and :class:`Prognoser`: what the engine asks of the components a plugin
  registers; :class:`Prediction`: what a prognoser's ``predict`` gives the cost function.
- :class:`StepRow`, :data:`Tick` and :class:`Replan`: one health tick and one replan as the
  observer hooks receive them.
- :class:`MissionView`: the narrow, read-only view of a running mission that observers receive
  (the kernel's :class:`missionsim.kernel.mission.MissionContext` is one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, get_type_hints

import numpy as np

__all__ = ["FaultModel", "HealthModel", "MissionView", "Prediction", "Prognoser", "Replan", "StepRow", "Tick",
           "tick_of"]


# ---- components --------------------------------------------------------------------------------

class FaultModel(Protocol):
    """What the engine asks of a fault model; arrays broadcast elementwise."""

    name: str
    process_var: float
    critical: float
    initial_mean: float
    initial_var: float
    #: the least value the fault can take (0 for a crack or a fade; -inf when unbounded)
    floor: float

    def drive(self, load: np.ndarray, duration: np.ndarray) -> np.ndarray:
        """Damage drive of applying ``load`` for ``duration`` seconds; additive over pieces."""

    def proxy(self, load: np.ndarray, duration: np.ndarray) -> np.ndarray:
        """Additive damage proxy of a piece for the cost-to-go edge weights (docs/reference.md
        §2.6)."""

    def mean_step(self, fault: np.ndarray, drive: np.ndarray) -> np.ndarray:
        """Noise-free transition of one tick under ``drive``."""

    def truth_step(self, fault: np.ndarray, drive: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Ground-truth transition of one tick: ``mean_step`` plus N(0, ``process_var``) noise,
        held at ``floor``: max(floor, mean_step(f, K) + w).

        Prognosers rely on this form (the particle prognoser draws the noise itself, shared by
        all candidate plans)."""

    def linearize(self, mean: np.ndarray, var: np.ndarray, drive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EKF prediction of one tick: the predicted mean and the (guarded) Jacobian dF/df."""


class HealthModel(Protocol):
    """A health model as its equations, the way NASA's ProgPy describes one
    (``PrognosticsModel``): named states, inputs, outputs and events, a state transition, an
    output equation, event states and thresholds; plus the scalar *health indicator* the
    planner's cost uses and its critical value (docs/architecture.md, Health models).

    States, inputs and outputs are arrays whose last axis follows :attr:`states`,
    :attr:`inputs` and :attr:`outputs`; every leading axis (plans, particles) broadcasts.  A
    scalar fault model (:class:`FaultModel`, e.g. the Paris law) is the one-state case:
    state ``fault``, input ``drive``, output ``fault``, event ``failure``, health = the fault
    (:class:`missionsim.health.base.FaultModelBase` derives these equations from its
    ``mean_step``).

    What the vehicle does reaches the model through its *drive*: ``drive(load, duration)`` of
    a piece, additive over the pieces of a health tick (a crack's stress-weighted time, a
    battery's charge), and ``tick_inputs(drive, dt)`` maps a tick's drive to the model's
    inputs (the crack's drive itself; a battery's mean current, charge / dt).
    """

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    events: tuple[str, ...]
    #: the health indicator at which the vehicle fails (``health(x) >= critical``)
    critical: float

    def initialize(self) -> tuple[np.ndarray, np.ndarray]:
        """The initial state's mean (n_x,) and covariance (n_x, n_x)."""

    def drive(self, load: np.ndarray, duration: np.ndarray) -> np.ndarray:
        """Drive of applying ``load`` for ``duration`` seconds; additive over pieces."""

    def proxy(self, load: np.ndarray, duration: np.ndarray) -> np.ndarray:
        """Additive damage proxy of a piece for the cost-to-go edge weights."""

    def tick_inputs(self, drive: np.ndarray, dt: float) -> np.ndarray:
        """The inputs (..., n_u) of a health tick of ``dt`` seconds under ``drive``."""

    def next_state(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Noise-free state transition of one tick of ``dt`` seconds, limits applied."""

    def process_cov(self, dt: float) -> np.ndarray:
        """Covariance (n_x, n_x) of one tick's additive process noise."""

    def apply_limits(self, x: np.ndarray) -> np.ndarray:
        """The state held within its physical limits (a crack at 0, a charge in range)."""

    def truth_step(self, x: np.ndarray, u: np.ndarray, dt: float,
                   rng: np.random.Generator) -> np.ndarray:
        """Ground-truth transition: ``next_state`` plus the model's process noise drawn from
        ``rng``, limits applied."""

    def output(self, x: np.ndarray) -> np.ndarray:
        """What the health monitor measures (..., n_z), before measurement noise."""

    def event_state(self, x: np.ndarray) -> np.ndarray:
        """Event states (..., n_e): 1 healthy, 0 at the event."""

    def threshold_met(self, x: np.ndarray) -> np.ndarray:
        """Whether each event's threshold is met (..., n_e)."""

    def health(self, x: np.ndarray) -> np.ndarray:
        """The scalar health indicator (...) the planner predicts and scores."""


class Prognoser(Protocol):
    """What the engine asks of a prognoser.

    A prognoser that draws random numbers (a particle filter) may also implement
    ``seed(rng: numpy.random.Generator)``
    (:class:`~missionsim.health.protocols.SeededPrognoser`); the kernel calls it once, before the
    first update, with a generator spawned from the mission's noise seed, so that a mission is
    reproducible.
    """

    name: str

    @property
    def mean(self) -> float:
        """Current estimate of the fault (after the last update)."""

    @property
    def var(self) -> float:
        """Variance of the current estimate."""

    def predict_tick(self, drive: float) -> None:
        """Propagate the estimate over one health tick under the measured load drive."""

    def update(self, measurement: float) -> None:
        """Correct the estimate with one health measurement."""

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        """Predict every plan: ``drives[k, t]`` is plan k's drive in future tick t (t < n_ticks[k])."""


@dataclass(frozen=True)
class Prediction:
    """Prognosis of a batch of plans at the end of each plan.

    ``mean``, ``var`` and ``fvar`` (the alpha-quantile, alpha = ``prognosis.risk``) of the fault at
    the end of each plan.  ``rul_ticks[k]`` is the number of ticks from the current tick boundary
    until the predicted alpha-quantile of plan k first reaches the critical fault; -1 when it never
    does within the plan (censored at the plan's horizon).

    Optional extras (None when a prognoser does not provide them; risk-averse cost functions say
    which they need):

    - ``cvar``: CVaR_alpha of the end-of-plan fault, the mean of its worst (1 - alpha) tail;
    - ``exceed``: P(fault at the end of the plan >= critical);
    - ``censored_fraction``: the mass of the RUL distribution censored at the plan's horizon
      (particles that never reach the critical fault within the plan; for a Gaussian prognoser
      P(fault at the end < critical));
    - ``rul_samples``: (n, particles) first tick at which each particle reaches the critical
      fault, -1 when it does not within the plan (censored, not dropped);
    - ``samples``: (n, S) equally weighted draws of the fault at the end of each plan (the
      particle prognoser's end-of-plan particles; a mixture's quantile points; a calibrated
      prediction's draws over its scores).  The calibration of the chosen plan
      (:func:`missionsim.health.calibration.pit`) uses them when present, else the Gaussian of
      ``mean`` and ``var``.
    """

    mean: np.ndarray
    var: np.ndarray
    fvar: np.ndarray
    rul_ticks: np.ndarray
    cvar: np.ndarray | None = None
    exceed: np.ndarray | None = None
    censored_fraction: np.ndarray | None = None
    rul_samples: np.ndarray | None = None
    samples: np.ndarray | None = None

    @property
    def censored(self) -> np.ndarray:
        """Whether each plan's RUL is censored at its horizon."""
        return self.rul_ticks < 0


# ---- what observers receive --------------------------------------------------------------------

class MissionView(Protocol):
    """What an observer hook sees of a running mission (``missionsim_mission_started``,
    ``missionsim_tick``, ``missionsim_replanned``, ``missionsim_mission_finished``).

    Read-only: an observer reads the mission's parts and keeps its own per-mission state in
    ``store``; it does not rebind them.  The parts are the mission's own objects: the scenario
    (:class:`missionsim.config.Scenario`), the seed of its noise, the true map
    (:class:`missionsim.world.grid.Grid`), the vehicle's belief of it, the fault model, the
    prognoser, the map estimator, the cost function, the SimPy environment and the processes
    (the vehicle, the health monitor, the navigator).
    """

    @property
    def scenario(self) -> Any: ...
    @property
    def seed(self) -> int: ...
    @property
    def grid(self) -> Any: ...
    @property
    def belief(self) -> Any: ...
    @property
    def fault_model(self) -> FaultModel: ...
    @property
    def prognoser(self) -> Prognoser: ...
    @property
    def estimator(self) -> Any: ...
    @property
    def cost_fn(self) -> Any: ...
    @property
    def env(self) -> Any: ...
    @property
    def vehicle(self) -> Any: ...
    @property
    def health(self) -> Any: ...
    @property
    def navigator(self) -> Any: ...
    @property
    def store(self) -> dict: ...


class StepRow(NamedTuple):
    """One health tick: a row of steps.parquet."""

    t: float
    x: float
    y: float
    speed: float
    terrain: float
    load: float  # the load averaged over the tick
    fault_true: float
    measurement: float
    fault_mean: float
    fault_var: float


#: where a tick's ``drive`` goes among the step row's fields: after the ``load``
_DRIVE_AT = StepRow._fields.index("load") + 1
_STEP_TYPES = list(get_type_hints(StepRow).items())

#: One health tick, as an observer sees it (``missionsim_tick``): ``number`` (ticks since the
#: start; 0 is the measurement at t = 0), the fields of its :class:`StepRow`, and after ``load``
#: the tick's ``drive``.
Tick: Any = NamedTuple("Tick", [("number", int), *_STEP_TYPES[:_DRIVE_AT],  # type: ignore[misc]
                                ("drive", float), *_STEP_TYPES[_DRIVE_AT:]])
Tick.__doc__ = ("One health tick, as an observer sees it: its number, the steps.parquet row "
                "and, after the load, the tick's drive.")
Tick.__module__ = __name__


def tick_of(number: int, row: StepRow, drive: float) -> Any:
    """The :class:`Tick` of tick ``number`` with step row ``row`` and drive ``drive``."""
    return Tick._make((number, *row[:_DRIVE_AT], drive, *row[_DRIVE_AT:]))


class Replan(NamedTuple):
    """One replan, as an observer sees it: its plans.parquet row number, time, position, decision."""

    number: int  # its row in plans.parquet
    t: float
    position: tuple[float, float]
    decision: Any
