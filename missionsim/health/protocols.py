"""The optional members of the components, declared: what a component may offer beyond its
required protocol (:class:`~missionsim.health.base.FaultModel`,
:class:`~missionsim.health.base.Prognoser`, a cost function), and how the engine finds out.

Every protocol here is ``runtime_checkable``: the engine asks ``isinstance(component, P)``,
never ``getattr``.

Compiled kernels.  A fault model may bring compiled versions of some of its equations
(:class:`CompiledLinearizeTick`, :class:`CompiledEKF`, :class:`CompiledParticles`).  It
declares them in the class attribute ``kernel_equations``: for each kernel, the names of the
equations (methods) it computes, e.g. ``{"particle_predict": ("mean_step",)}``.  A filter runs a
kernel only when :func:`uses_kernel` says so: the kernel is declared, and no class between the
model's own and the one that defines the kernel replaces one of its equations.  So a subclass
that overrides ``mean_step`` runs the plain particle path with its own ``mean_step``, until it
brings a ``particle_predict`` of its own; one that changes only, say, ``drive`` keeps the
kernels.  The plain paths (:func:`missionsim.health.ekf.ekf_predict_reference`,
:func:`missionsim.health.particle.particle_predict_reference`) work for any model, and the
contract kit (:func:`missionsim.testing.check_fault_model`) checks that a kernel gives their
numbers.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from missionsim.contracts import Prediction

#: the optional compiled members of a fault model
KERNELS = ("linearize_tick", "ekf_predict", "particle_predict")


@runtime_checkable
class CompiledLinearizeTick(Protocol):
    """A fault model with ``linearize`` of one scalar state, without arrays (the EKF estimator
    calls it once per health tick)."""

    kernel_equations: ClassVar[Mapping[str, tuple[str, ...]]]

    def linearize_tick(self, mean: float, var: float, drive: float) -> tuple[float, float]:
        """The predicted mean and the Jacobian of one tick from N(mean, var), as floats."""
        ...


@runtime_checkable
class CompiledEKF(Protocol):
    """A fault model with a compiled EKF prediction along many plans: the numbers of
    :func:`missionsim.health.ekf.ekf_predict_reference`."""

    kernel_equations: ClassVar[Mapping[str, tuple[str, ...]]]

    def ekf_predict(self, mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray,
                    z_alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every plan's end-of-plan mean and variance, and the first tick at which
        mean + z_alpha sd reaches the critical fault (-1: never within the plan)."""
        ...


@runtime_checkable
class CompiledParticles(Protocol):
    """A fault model with a compiled particle prediction along many plans: the numbers of
    :func:`missionsim.health.particle.particle_predict_reference`."""

    kernel_equations: ClassVar[Mapping[str, tuple[str, ...]]]

    def particle_predict(self, particles: np.ndarray, drives: np.ndarray, n_ticks: np.ndarray,
                         noise: np.ndarray, critical: float) -> tuple[np.ndarray, np.ndarray]:
        """Every particle along every plan (``noise[t]``: the process noise of tick t of every
        particle, shared by all plans): the end-of-plan faults (n, N) and the first tick at
        which each reaches ``critical`` (-1: never)."""
        ...


def implements(obj: Any, protocol: type) -> bool:
    """``isinstance(obj, protocol)``, decided once per class of ``obj``: the members these
    protocols declare are the class's own (methods and class variables), and a runtime protocol
    check costs tens of microseconds, which a mission pays for every component it builds."""
    key = (type(obj), protocol)
    found = _IMPLEMENTS.get(key)
    if found is None:
        found = _IMPLEMENTS[key] = isinstance(obj, protocol)
    return found


_IMPLEMENTS: dict[tuple[type, type], bool] = {}


def declares(factory: Any, protocol: type) -> bool:
    """``isinstance(factory, protocol)`` for a registered component factory, decided once per
    factory class (by identity; its own members are what the check reads): a campaign's
    validation asks it of every run's components.  A factory that is not a class (a function,
    an instance) is asked every time."""
    if not isinstance(factory, type):
        return isinstance(factory, protocol)
    key = (id(factory), protocol)
    found = _DECLARES.get(key)
    if found is None or found[0] is not factory:
        found = _DECLARES[key] = (factory, isinstance(factory, protocol))
    return found[1]


#: (id(class), protocol) -> (the class, the answer): the class is kept, so its id is not reused
_DECLARES: dict[tuple[int, type], tuple[type, bool]] = {}


def uses_kernel(model: Any, kernel: str) -> bool:
    """Whether a filter runs ``model``'s compiled ``kernel`` (one of :data:`KERNELS`) for it:
    the model's class declares the kernel in ``kernel_equations`` and computes the kernel's
    equations with the methods of the class that defines the kernel (or of a class above it)."""
    cls: Any = type(model)
    return _uses_kernel(cls, kernel)


@functools.cache
def _uses_kernel(cls: Any, kernel: str) -> bool:
    declared = getattr(cls, "kernel_equations", None)
    if not isinstance(declared, Mapping) or kernel not in declared:
        return False
    mro = cls.__mro__
    rank = {name: next((i for i, c in enumerate(mro) if name in vars(c)), None)
            for name in (kernel, *declared[kernel])}
    owner = rank[kernel]
    if owner is None or not callable(getattr(cls, kernel)):
        return False
    return all(at is not None and at >= owner for at in rank.values())


def undeclared_kernels(model: Any) -> list[str]:
    """The compiled members ``model`` has but does not declare in ``kernel_equations`` (no
    filter runs them)."""
    declared = getattr(type(model), "kernel_equations", None) or {}
    return [k for k in KERNELS if callable(getattr(model, k, None)) and k not in declared]


@runtime_checkable
class ChecksConfig(Protocol):
    """A component (its factory) with a rule across its keys: ``check_config(config)`` gives
    None, or ``(key, message)`` for the key that breaks it."""

    def check_config(self, config: Any) -> tuple[str, str] | None:
        ...


@runtime_checkable
class ChecksScenario(Protocol):
    """A component (its factory) with a rule across sections, e.g. a prognoser that works
    with one fault model only: ``check_scenario(scenario, registry)`` gives None, or ``(dotted
    key, message)`` for the key that breaks it.  Checked when the scenario is read, with the
    :class:`~missionsim.plugins.Registry` it is read against (to look up the other
    components)."""

    def check_scenario(self, scenario: Any, registry: Any) -> tuple[str, str] | None:
        ...


@runtime_checkable
class SeededPrognoser(Protocol):
    """A prognoser that draws random numbers: the kernel calls ``seed(rng)`` once, before the
    first update, with a generator spawned from the mission's noise seed."""

    def seed(self, rng: np.random.Generator) -> None:
        ...


@runtime_checkable
class PrognosisTerm(Protocol):
    """A cost function that scores plans by another prognosis term P than
    ``prediction.fvar`` (e.g. CVaR): ``prognosis_term(prediction)``, one value per plan."""

    def prognosis_term(self, prediction: Prediction) -> np.ndarray:
        ...


@runtime_checkable
class TerrainDistributionMember(Protocol):
    """A terrain estimator that says how unsure it is: ``distribution(terrain, observed,
    obstacle)`` is the predictive distribution of the terrain of one unobserved cell (a
    :class:`missionsim.world.estimators.TerrainDistribution`), of which ``estimate`` is the point
    value the cost-to-go field uses.  ``prognosis.unseen_terrain = "sampled"`` draws the unseen
    cells of every plan from it."""

    def distribution(self, terrain: np.ndarray, observed: np.ndarray, obstacle: float) -> Any:
        ...


@runtime_checkable
class UsesTerrainValues(Protocol):
    """A terrain estimator whose support is the map's terrain values: the kernel calls
    ``bind_terrain_values(values)`` once, with ``map.terrain_values``, before the first
    estimate."""

    def bind_terrain_values(self, values: tuple[float, ...]) -> None:
        ...


# ---- health models as equations (missionsim.contracts.HealthModel) ----------------------------

@runtime_checkable
class StateJacobian(Protocol):
    """A health model that gives the Jacobian of its transition (else the filters take it by
    central differences, :func:`missionsim.health.equations.numeric_jacobian`)."""

    def state_jacobian(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """d next_state / dx, (..., n_x, n_x)."""
        ...


@runtime_checkable
class OutputJacobian(Protocol):
    """A health model that gives the Jacobian of its output equation."""

    def output_jacobian(self, x: np.ndarray) -> np.ndarray:
        """d output / dx, (..., n_z, n_x)."""
        ...


@runtime_checkable
class HealthGradient(Protocol):
    """A health model that gives the gradient of its health indicator (else the filters take
    it by central differences, :func:`missionsim.health.equations.health_gradient`)."""

    def health_gradient(self, x: np.ndarray) -> np.ndarray:
        """d health / dx, (..., n_x)."""
        ...


@runtime_checkable
class CompiledEquations(Protocol):
    """A scalar model whose equations are compiled: the filters' compiled loops
    (:mod:`missionsim.health.filter_kernels`) call them.

    ``compiled_equations`` is a :class:`missionsim.health.filter_kernels.Equations`: numba
    functions for some of the model's equations (``mean_step``, ``linearize``) with the
    signatures of that module, and optionally its *bindings*, cached numba functions that pass
    them to the filters' loops (a Python call of a loop with a function argument costs tens of
    microseconds; a binding, a few).  ``equation_parameters()`` gives the float64 array the
    compiled equations take.  A filter calls a compiled equation only when the class that
    declares ``compiled_equations`` (or one below it) also defines the Python method of that
    name: a subclass that replaces ``mean_step`` runs the plain path with its own, until it
    declares compiled equations of its own (:func:`compiled_equation`)."""

    compiled_equations: ClassVar[Any]

    def equation_parameters(self) -> np.ndarray:
        ...


class LazyEquations:
    """A model's ``compiled_equations`` kept in another module, imported when a filter first
    asks for one of them (``equations.linearize``, ``equations.bindings``): the module's
    ``EQUATIONS`` (a :class:`missionsim.health.filter_kernels.Equations`).

    Registering the model, or a run that does not use its compiled equations, then imports
    neither numba's kernels of the model nor the filters' loops, and loads nothing from
    numba's cache (a cache load costs 5-30 ms a function, and compiling one, seconds).
    """

    def __init__(self, module: str) -> None:
        self.module = module

    @functools.cached_property
    def equations(self) -> Any:
        """The module's ``EQUATIONS``, imported on first use."""
        return importlib.import_module(self.module).EQUATIONS

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):  # copy, pickle and the protocols' checks probe dunders
            raise AttributeError(name)
        return getattr(self.equations, name)

    def __repr__(self) -> str:
        return f"LazyEquations({self.module!r})"


def compiled_equation(model: Any, name: str) -> Any:
    """The compiled equation ``name`` ("mean_step" or "linearize") a filter calls for
    ``model``, or None: the model declares it, and no class below the declaring one replaces
    the Python method of that name."""
    cls: Any = type(model)
    return _compiled_equation(cls, name)


@functools.cache
def _compiled_equation(cls: Any, name: str) -> Any:
    mro = cls.__mro__
    owner = next((i for i, c in enumerate(mro) if "compiled_equations" in vars(c)), None)
    if owner is None:
        return None
    equations = vars(mro[owner])["compiled_equations"]
    fn = getattr(equations, name, None)
    if fn is None:
        return None
    defined = next((i for i, c in enumerate(mro) if name in vars(c)), None)
    return fn if defined is not None and defined >= owner else None
