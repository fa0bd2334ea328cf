"""A NASA ProgPy ``PrognosticsModel`` as a missionsim health model (``fault.model = "progpy"``).

:class:`ProgPyModel` implements :class:`missionsim.contracts.HealthModel` on top of a ProgPy
model: its states, inputs, outputs and events are the ProgPy model's; ``initialize`` is its
``initialize()`` (with a spread of ``fault.initial_noise``); ``next_state`` is its
``next_state`` followed by its ``state_limits``; ``output``, ``event_state`` and
``threshold_met`` are its own (the event states held within [0, 1]); the health indicator is
1 - the event state of the failure event (``fault.progpy_event``), critical at 1.

Every array is (..., n) with the names on the last axis; the leading axes (plans, particles)
are flattened into one ProgPy container of shape (n, M), which a vectorised ProgPy model
(``is_vectorized``) steps at once (a model that is not vectorised is stepped column by column).
For ``BatteryCircuit`` with ProgPy's default Euler step, the equations run in a numba
transcription (:mod:`missionsim_progpy.battery_kernels`), checked equal to ProgPy's by the
tests; ``fault.compiled = false`` runs ProgPy's own.

Process noise: ProgPy's 'normal' process noise, x += dt N(0, process_noise) after
``next_state`` and before the limits, as ProgPy's own simulation applies it.  ProgPy draws it
from numpy's global generator; :meth:`ProgPyModel.noisy_step` draws the same distribution from
the mission's seeded generator instead, so a mission is reproducible.

Loading (docs/plugins.md, ProgPy models): a vehicle on terrain te at speed v applies the
paper's load L = 50 (v te^0.2 + te v^0.5); the model's one input (a battery's current) is
idle_current + amps_per_load L.  The drive of a piece of duration d is the charge it draws,
(idle_current + amps_per_load L) d (C, additive over the pieces of a tick), and the tick's
input is drive / dt, the tick's mean current.
"""

from __future__ import annotations

import functools
import importlib
import math
from typing import Any

import numpy as np

from missionsim.health import equations
from missionsim.params import Param, Table, param_values, plain

#: the parameters every ProgPy model takes besides its own ``default_parameters``
GENERIC_PARAMETERS = ("x0", "integration_method", "measurement_noise_dist",
                      "process_noise_dist", "t0", "dt")
#: ProgPy parameters that the scenario gives through missionsim's own keys
OWN_KEYS = {"process_noise": "fault.process_noise", "measurement_noise": "fault.measurement_noise"}


class ModelProblem(ValueError):
    """A ``[fault]`` key that cannot build the ProgPy model: ``key`` and a one-line message."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key
        self.message = message


def model_class(name: str) -> type:
    """The ProgPy model class ``name``: a ``progpy.models`` class, or ``module:Class``."""
    import progpy

    if not name:
        raise ModelProblem("progpy_model", "must name a progpy.models class or module:Class")
    if ":" in name:
        module_name, _, attr = name.partition(":")
        if not module_name or not attr:
            raise ModelProblem("progpy_model", f"{name!r} is not of the form module:Class")
        try:
            module = importlib.import_module(module_name)
        except Exception as e:
            raise ModelProblem("progpy_model", f"cannot import module {module_name!r}: "
                               f"{type(e).__name__}: {e}") from None
        cls = getattr(module, attr, None)
        if cls is None:
            raise ModelProblem("progpy_model", f"module {module_name!r} has no {attr!r}")
    else:
        import progpy.models as models

        cls = getattr(models, name, None)
        if cls is None:
            known = sorted(n for n, c in vars(models).items() if isinstance(c, type)
                           and issubclass(c, progpy.PrognosticsModel))
            raise ModelProblem("progpy_model", f"progpy.models has no model {name!r} (it has "
                               f"{', '.join(known)}; or give module:Class)")
    if not (isinstance(cls, type) and issubclass(cls, progpy.PrognosticsModel)):
        raise ModelProblem("progpy_model", f"{name!r} is not a progpy.PrognosticsModel class")
    return cls


def _by_name(value: Any, names: tuple[str, ...], key: str, what: str) -> np.ndarray:
    """A number for every name, or a table by name (names left out: 0)."""
    if not hasattr(value, "items"):
        return np.full(len(names), float(value))
    unknown = [k for k in value if k not in names]
    if unknown:
        raise ModelProblem(key, f"{unknown[0]!r} is not a {what} of the model (its {what}s: "
                           f"{', '.join(names)})")
    return np.array([float(value.get(n, 0.0)) for n in names])


@functools.lru_cache(maxsize=32)
def build(model: str, parameters: Any) -> Any:
    """The ProgPy model ``model`` (class name or module:Class) built with ``parameters`` (a
    :class:`missionsim.params.Table`), checked: every name a parameter of the model, no noise
    given twice, an initial state of finite numbers.  Cached: a campaign builds each model once
    per process (ProgPy models are not changed after construction here)."""
    cls = model_class(model)
    known = {*cls.default_parameters, *GENERIC_PARAMETERS}
    for name in parameters:
        if name in OWN_KEYS:
            raise ModelProblem(f"parameters.{name}", f"give it as {OWN_KEYS[name]} (missionsim "
                               "draws the noise itself)")
        if name not in known:
            raise ModelProblem(f"parameters.{name}", f"is not a parameter of {cls.__name__} "
                               f"(its parameters: {', '.join(sorted(cls.default_parameters))})")
    dist = str(parameters.get("process_noise_dist", "normal")).lower()
    if dist not in ("normal", "gaussian"):
        raise ModelProblem("parameters.process_noise_dist", f"{dist!r}: missionsim draws "
                           "ProgPy's 'normal' process noise only")
    try:
        instance = cls(**plain(parameters))
    except Exception as e:  # ProgPy's own check of a value
        raise ModelProblem("parameters", f"{cls.__name__}({', '.join(parameters)}) raised "
                           f"{type(e).__name__}: {e}") from None
    if len(instance.inputs) != 1:
        raise ModelProblem("progpy_model", f"{cls.__name__} has {len(instance.inputs)} inputs "
                           f"({', '.join(instance.inputs) or 'none'}); the vehicle's load drives "
                           "a model of exactly one input")
    if not instance.events:
        raise ModelProblem("progpy_model", f"{cls.__name__} has no event to fail at")
    try:
        x0 = instance.initialize()
        values = np.array([float(x0[s]) for s in instance.states])
    except Exception as e:
        raise ModelProblem("parameters", f"{cls.__name__}.initialize() raised "
                           f"{type(e).__name__}: {e}") from None
    bad = [s for s, v in zip(instance.states, values) if not math.isfinite(v)]
    if bad:
        raise ModelProblem("parameters.x0" if "x0" in parameters else "parameters",
                           f"{cls.__name__}.initialize() gives no finite value of state "
                           f"{', '.join(bad)} (a table x0 must give every state: "
                           f"{', '.join(instance.states)})")
    return instance


class ProgPyModel:
    """A ProgPy ``PrognosticsModel`` as a :class:`missionsim.contracts.HealthModel`."""

    name = "progpy"
    params = {
        "progpy_model": Param("BatteryCircuit", "the ProgPy model: a progpy.models class, or "
                              "module:Class of a PrognosticsModel of your own"),
        "parameters": Param({}, "passed to the model's constructor as they are (its "
                            "default_parameters' names; x0 a table of every state)"),
        "process_noise": Param(0.0, "ProgPy's process noise: standard deviation of the "
                               "per-second noise, x += dt N(0, sd) per tick; a number for every "
                               "state or a table by state (0: none)", ge=0.0, by_name=True),
        "initial_noise": Param(0.0, "standard deviation of the initial state about "
                               "initialize() (a number or a table by state)", ge=0.0,
                               by_name=True),
        "measurement_noise": Param(0.0, "standard deviation of each output's measurement (a "
                                   "number or a table by output); 0: health.measurement_var "
                                   "for every output", ge=0.0, by_name=True),
        "progpy_event": Param("", "the failure event (default: the model's first event)"),
        "idle_current": Param(0.5, "the input at rest: a battery's current in A drawn by the "
                              "computer, sensors and radio whatever the vehicle does", ge=0.0),
        "amps_per_load": Param(0.1, "the input per unit of the paper's load L(terrain, speed): "
                               "a battery's traction current in A per unit load", ge=0.0),
        "compiled": Param(True, "run BatteryCircuit's numba transcription of its equations "
                          "(false: ProgPy's own)"),
    }

    #: the health indicator's critical value: the event state reaches 0
    critical = 1.0
    #: the health indicator 1 - event state is never below 0
    floor = 0.0

    def __init__(self, config: Any) -> None:
        p = param_values(config, self.params)
        p["parameters"] = Table(p["parameters"])
        self.config = p
        self.progpy = build(str(p["progpy_model"]), p["parameters"])
        m = self.progpy
        self.states = tuple(m.states)
        self.inputs = tuple(m.inputs)
        self.outputs = tuple(m.outputs)
        self.events = tuple(m.events)
        event = str(p["progpy_event"]) or self.events[0]
        if event not in self.events:
            raise ModelProblem("progpy_event", f"{event!r} is not an event of "
                               f"{type(m).__name__} (its events: {', '.join(self.events)})")
        self.event = event
        self.event_index = self.events.index(event)
        self.process_noise = _by_name(p["process_noise"], self.states, "process_noise", "state")
        self.initial_noise = _by_name(p["initial_noise"], self.states, "initial_noise", "state")
        sd = _by_name(p["measurement_noise"], self.outputs, "measurement_noise", "output")
        if hasattr(p["measurement_noise"], "items") and np.any(sd <= 0):
            missing = [o for o, s in zip(self.outputs, sd) if s <= 0]
            raise ModelProblem("measurement_noise", f"a table must give every output a "
                               f"positive value; {', '.join(missing)} has none")
        #: the variance of each output's measurement (None: health.measurement_var)
        self.measurement_var = None if not np.any(sd > 0) else sd * sd
        self.idle_current = float(p["idle_current"])
        self.amps_per_load = float(p["amps_per_load"])
        x0 = m.initialize()
        self.x0 = np.array([float(x0[s]) for s in self.states])
        #: the states' typical sizes (the difference steps of numeric Jacobians)
        self.state_scale = np.maximum(np.abs(self.x0), 1.0)
        limits = m.state_limits
        self.lower = np.array([float(limits.get(s, (-math.inf, math.inf))[0]) for s in self.states])
        self.upper = np.array([float(limits.get(s, (-math.inf, math.inf))[1]) for s in self.states])
        self._limited = bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())
        self.kernels = self._kernels() if p["compiled"] else None

    @staticmethod
    def check_config(config: Any) -> tuple[str, str] | None:
        """The ProgPy model must build from the keys: one line naming the key otherwise."""
        try:
            ProgPyModel(config)
        except ModelProblem as e:
            return e.key, e.message
        return None

    def _kernels(self) -> Any:
        """The numba transcription of BatteryCircuit and its parameter array, where it is
        BatteryCircuit's own equations with ProgPy's Euler step; else None."""
        from progpy.models import BatteryCircuit

        m = self.progpy
        if type(m) is not BatteryCircuit or "integration_method" in self.config["parameters"]:
            return None
        from missionsim_progpy import battery_kernels

        return battery_kernels, battery_kernels.parameter_array(m.parameters)

    # ---- loading --------------------------------------------------------------------------

    def drive(self, load: Any, duration: Any) -> np.ndarray:
        """The charge (C) of a piece: (idle_current + amps_per_load L) duration."""
        return ((self.idle_current + self.amps_per_load * np.asarray(load, dtype=float))
                * np.asarray(duration, dtype=float))

    proxy = drive  # the charge drawn is additive along a path

    def tick_inputs(self, drive: Any, dt: float) -> np.ndarray:
        """The tick's one input, its mean: drive / dt (a battery's mean current, A)."""
        return (np.asarray(drive, dtype=float) / float(dt))[..., None]

    # ---- the equations --------------------------------------------------------------------

    def initialize(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x0.copy(), np.diag(self.initial_noise ** 2)

    def process_cov(self, dt: float) -> np.ndarray:
        """diag((dt sd)^2): ProgPy's x += dt N(0, sd)."""
        return np.diag((float(dt) * self.process_noise) ** 2)

    def apply_limits(self, x: Any) -> np.ndarray:
        """ProgPy's ``state_limits``: each state clipped to its range (no warning)."""
        x = np.asarray(x, dtype=float)
        return np.clip(x, self.lower, self.upper) if self._limited else x

    def next_state(self, x: Any, u: Any, dt: float) -> np.ndarray:
        x, u, shape = self._flat(x, u)
        if self.kernels is not None:  # the kernel applies BatteryCircuit's limits itself
            k, p = self.kernels
            out = np.empty_like(x)
            k.next_state(p, x, u[:, 0].copy(), float(dt), True, out)
            return out.reshape(shape)
        return self.apply_limits(self._unlimited(x, u, dt)).reshape(shape)

    def noisy_step(self, x: Any, u: Any, dt: float, rng: np.random.Generator) -> np.ndarray:
        """ProgPy's 'normal' process noise, drawn from ``rng`` (ProgPy draws it from numpy's
        global generator): limits(next_state + dt N(0, process_noise))."""
        x, u, shape = self._flat(x, u)
        noise = float(dt) * self.process_noise * rng.standard_normal(x.shape)
        return self.apply_limits(self._unlimited(x, u, dt) + noise).reshape(shape)

    def _unlimited(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The model's next_state of every row (M, n_x), before the limits."""
        if self.kernels is None:
            return self._progpy_next(x, u, dt)
        k, p = self.kernels
        out = np.empty_like(x)
        k.next_state(p, x, np.ascontiguousarray(u[:, 0]), float(dt), False, out)
        return out

    def output(self, x: Any) -> np.ndarray:
        x, shape = self._flat_x(x)
        if self.kernels is not None:
            k, p = self.kernels
            out = np.empty((x.shape[0], len(self.outputs)))
            k.output(p, x, out)
        else:
            out = self._progpy_call(self.progpy.output, x, self.outputs)
        return out.reshape(shape[:-1] + (len(self.outputs),))

    def event_state(self, x: Any) -> np.ndarray:
        """ProgPy's event states, held within [0, 1] (ProgPy's own go below 0 past an event,
        and a BatteryCircuit charged above qMax - CMax + CMax above 1)."""
        es = self.progpy_event_state(x)
        return np.minimum(np.maximum(es, 0.0), 1.0)

    def progpy_event_state(self, x: Any) -> np.ndarray:
        """ProgPy's own event states (..., n_e), unclipped."""
        x, shape = self._flat_x(x)
        if self.kernels is not None:
            k, p = self.kernels
            out = np.empty((x.shape[0], 1))
            k.event_state(p, x, out[:, 0])
        else:
            out = self._progpy_call(self.progpy.event_state, x, self.events)
        return out.reshape(shape[:-1] + (len(self.events),))

    def threshold_met(self, x: Any) -> np.ndarray:
        x, shape = self._flat_x(x)
        if self.kernels is not None:
            k, p = self.kernels
            out = np.empty((x.shape[0], 1), dtype=np.bool_)
            k.threshold_met(p, x, out[:, 0])
        else:
            out = self._progpy_call(self.progpy.threshold_met, x, self.events).astype(bool)
        return out.reshape(shape[:-1] + (len(self.events),))

    def state_jacobian(self, x: Any, u: Any, dt: float) -> np.ndarray:
        """d next_state / dx (..., n_x, n_x): BatteryCircuit's by hand, any other model's by
        central differences."""
        if self.kernels is None:
            return equations.numeric_jacobian(lambda y: self.next_state(y, u, dt),
                                              np.asarray(x, dtype=float), self.state_scale)
        x, u, shape = self._flat(x, u)
        k, p = self.kernels
        out = np.empty((x.shape[0], x.shape[1], x.shape[1]))
        k.state_jacobian(p, x, np.ascontiguousarray(u[:, 0]), float(dt), out)
        return out.reshape(shape + (shape[-1],))

    def output_jacobian(self, x: Any) -> np.ndarray:
        """d output / dx (..., n_z, n_x)."""
        if self.kernels is None:
            return equations.numeric_jacobian(self.output, np.asarray(x, dtype=float),
                                              self.state_scale)
        x, shape = self._flat_x(x)
        k, p = self.kernels
        out = np.empty((x.shape[0], len(self.outputs), x.shape[1]))
        k.output_jacobian(p, x, out)
        return out.reshape(shape[:-1] + out.shape[1:])

    def health_gradient(self, x: Any) -> np.ndarray:
        """d health / dx (..., n_x)."""
        if self.kernels is None:
            return equations.numeric_jacobian(lambda y: self.health(y)[..., None],
                                              np.asarray(x, dtype=float),
                                              self.state_scale)[..., 0, :]
        x, shape = self._flat_x(x)
        k, p = self.kernels
        out = np.empty_like(x)
        k.health_gradient(p, x, out)
        return out.reshape(shape)

    def health(self, x: Any) -> np.ndarray:
        """1 - the failure event's state: 0 fresh, 1 at the event (critical)."""
        return 1.0 - self.event_state(x)[..., self.event_index]

    # ---- ProgPy's own path ----------------------------------------------------------------

    def _flat(self, x: Any, u: Any) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape[:-1] == u.shape[:-1]:  # the filters' case: no broadcasting
            return (np.ascontiguousarray(x.reshape(-1, x.shape[-1])),
                    np.ascontiguousarray(u.reshape(-1, u.shape[-1])), x.shape)
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1]) + (x.shape[-1],)
        xs = np.ascontiguousarray(np.broadcast_to(x, shape).reshape(-1, shape[-1]))
        us = np.ascontiguousarray(np.broadcast_to(u, shape[:-1] + (u.shape[-1],))
                                  .reshape(-1, u.shape[-1]))
        return xs, us, shape

    @staticmethod
    def _flat_x(x: Any) -> tuple[np.ndarray, tuple[int, ...]]:
        x = np.asarray(x, dtype=float)
        return np.ascontiguousarray(x.reshape(-1, x.shape[-1])), x.shape

    def _progpy_next(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """ProgPy's next_state of every row (no limits, no noise), (M, n_x)."""
        m = self.progpy
        if m.is_vectorized:
            nxt = m.next_state(m.StateContainer(x.T.copy()), m.InputContainer(u.T.copy()),
                               float(dt))
            return _matrix(nxt, self.states, x.shape[0])
        rows = [_matrix(m.next_state(m.StateContainer(x[k][:, None].copy()),
                                     m.InputContainer(u[k][:, None].copy()), float(dt)),
                        self.states, 1)[0] for k in range(x.shape[0])]
        return np.array(rows).reshape(x.shape)

    def _progpy_call(self, fn: Any, x: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
        """A ProgPy equation of the state (output, event_state, threshold_met), (M, n)."""
        m = self.progpy
        if m.is_vectorized:
            return _matrix(fn(m.StateContainer(x.T.copy())), names, x.shape[0])
        return np.array([_matrix(fn(m.StateContainer(x[k][:, None].copy())), names, 1)[0]
                         for k in range(x.shape[0])]).reshape(x.shape[0], len(names))


def _matrix(result: Any, names: tuple[str, ...], rows: int) -> np.ndarray:
    """A ProgPy container or dict of ``names`` as an array (rows, len(names))."""
    if hasattr(result, "matrix") and list(getattr(result, "_keys", ())) == list(names):
        mat = np.asarray(result.matrix, dtype=float)  # (n, M), one column a row of ours
        return np.broadcast_to(mat.T, (rows, len(names))).astype(float)
    return np.stack([np.broadcast_to(np.asarray(result[n], dtype=float).reshape(-1), (rows,))
                     for n in names], axis=-1)
