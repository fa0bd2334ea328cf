"""A battery as a two-state equivalent circuit (``fault.model = "rc_battery"``): the built-in
health model with several states, measured through its voltage (docs/reference.md §2.5).

States: ``charge`` q (coulombs drawn since full) and ``polarization`` v_p (volts across the
RC pair).  Input: the current ``i`` (A).  Output: the terminal voltage ``v``.  Event: ``EOD``
(end of discharge), when v falls to ``v_eod``.  For a constant current over a tick of dt
seconds the transition is exact:

    q'   = q + i dt
    v_p' = v_p e^(-dt / tau) + r1 i (1 - e^(-dt / tau))
    v    = E0 - K Q / (Q - q) + A e^(-B q / Q) - v_p        (Shepherd's discharge curve)

The health indicator the planner scores is 1 - the EOD event state, with the event state
(v - v_eod) / (v_full - v_eod) within [0, 1] (v_full: the voltage of a full, rested battery);
the vehicle fails at 1.  What the vehicle does reaches it as charge: a piece at load L for
dt seconds draws (``idle_current`` + ``amps_per_load`` L) dt coulombs (the drive, additive
over pieces, and the damage proxy of the cost-to-go field); a tick's current is its charge /
dt.  Process noise: ``process_var`` (C^2 per tick) on the charge and ``polarization_var``
(V^2 per tick) on the polarization; ``initial_mean`` and ``initial_var`` are the charge
already drawn at the start (C, C^2).  ``critical`` is 1 whatever ``fault.critical`` says.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values


class RCBattery:
    """Shepherd's discharge curve behind one RC pair: charge and polarization, measured
    through the terminal voltage."""

    name = "rc_battery"
    states = ("charge", "polarization")
    inputs = ("i",)
    outputs = ("v",)
    events = ("EOD",)
    params = {
        "capacity": Param(7600.0, "charge Q the battery holds when full [C]", gt=0.0),
        "e0": Param(4.0, "constant voltage E0 of the discharge curve [V]", gt=0.0),
        "k_polarization": Param(0.01, "polarization constant K of the curve [V]", ge=0.0),
        "a_exponential": Param(0.25, "amplitude A of the exponential zone [V]", ge=0.0),
        "b_exponential": Param(3.0, "decay B of the exponential zone, per capacity drawn",
                               ge=0.0),
        "r1": Param(0.05, "resistance of the RC pair [ohm]", ge=0.0),
        "tau": Param(30.0, "time constant of the RC pair [s]", gt=0.0),
        "v_eod": Param(3.2, "voltage at the end of discharge [V]", gt=0.0),
        "idle_current": Param(0.5, "current of the electronics and sensors [A]", ge=0.0),
        "amps_per_load": Param(0.08, "motor current per unit of the vehicle's load L [A]",
                               gt=0.0),
        "polarization_var": Param(1e-8, "process noise of the polarization per tick [V^2]",
                                  ge=0.0),
    }
    #: the event state's indicator fails at 1
    critical = 1.0
    #: the health indicator 1 - event state is never below 0
    floor = 0.0

    def __init__(self, config: Any) -> None:
        p = param_values(config, self.params)
        self.capacity = float(p["capacity"])
        self.e0 = float(p["e0"])
        self.k = float(p["k_polarization"])
        self.a = float(p["a_exponential"])
        self.b = float(p["b_exponential"])
        self.r1 = float(p["r1"])
        self.tau = float(p["tau"])
        self.v_eod = float(p["v_eod"])
        self.idle_current = float(p["idle_current"])
        self.amps_per_load = float(p["amps_per_load"])
        self.process_var = float(config.process_var)
        self.polarization_var = float(p["polarization_var"])
        self.initial_mean = float(config.initial_mean)
        self.initial_var = float(config.initial_var)
        self.v_full = float(self._voltage(np.array(0.0), np.array(0.0)))
        self.state_scale = np.array([self.capacity * 1e-3, 1e-3])
        if not self.v_full > self.v_eod:
            raise ValueError(f"fault.v_eod = {self.v_eod:g} V must be below the voltage of a "
                             f"full battery ({self.v_full:.4g} V)")

    @classmethod
    def check_config(cls, config: Any) -> tuple[str, str] | None:
        try:
            cls(config)
        except ValueError as err:
            return "fault.v_eod", str(err)
        return None

    # -- what the vehicle does ----------------------------------------------------------
    def drive(self, load: Any, duration: Any) -> np.ndarray:
        """The charge drawn [C]: (idle current + amps_per_load L) dt."""
        return ((self.idle_current + self.amps_per_load * np.asarray(load, dtype=float))
                * np.asarray(duration, dtype=float))

    proxy = drive  # the charge drawn along a path: exact and additive

    def tick_inputs(self, drive: Any, dt: float) -> np.ndarray:
        return (np.asarray(drive, dtype=float) / dt)[..., None]

    # -- the equations ------------------------------------------------------------------
    def initialize(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([self.initial_mean, 0.0]),
                np.diag([self.initial_var, 0.0]))

    def next_state(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        i = np.asarray(u, dtype=float)[..., 0]
        decay = math.exp(-dt / self.tau)
        q = x[..., 0] + i * dt
        vp = x[..., 1] * decay + self.r1 * i * (1.0 - decay)
        return self.apply_limits(np.stack([q, vp], axis=-1))

    def state_jacobian(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        jac = np.zeros(np.shape(x)[:-1] + (2, 2))
        full = np.asarray(x, dtype=float)[..., 0] < self._q_max
        jac[..., 0, 0] = np.where(full, 1.0, 0.0)
        jac[..., 1, 1] = math.exp(-dt / self.tau)
        return jac

    def process_cov(self, dt: float) -> np.ndarray:
        return np.diag([self.process_var, self.polarization_var])

    @property
    def _q_max(self) -> float:
        return self.capacity * (1.0 - 1e-9)

    def apply_limits(self, x: np.ndarray) -> np.ndarray:
        x = np.array(x, dtype=float)
        x[..., 0] = np.clip(x[..., 0], 0.0, self._q_max)
        return x

    def _voltage(self, q: np.ndarray, vp: np.ndarray) -> np.ndarray:
        Q = self.capacity
        q = np.minimum(q, self._q_max)
        return self.e0 - self.k * Q / (Q - q) + self.a * np.exp(-self.b * q / Q) - vp

    def output(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return self._voltage(x[..., 0], x[..., 1])[..., None]

    def output_jacobian(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        Q = self.capacity
        q = np.minimum(x[..., 0], self._q_max)
        jac = np.empty(x.shape[:-1] + (1, 2))
        jac[..., 0, 0] = -self.k * Q / (Q - q) ** 2 - self.a * self.b / Q * np.exp(-self.b * q / Q)
        jac[..., 0, 1] = -1.0
        return jac

    def event_state(self, x: np.ndarray) -> np.ndarray:
        v = self.output(x)
        return np.clip((v - self.v_eod) / (self.v_full - self.v_eod), 0.0, 1.0)

    def threshold_met(self, x: np.ndarray) -> np.ndarray:
        return self.output(x) <= self.v_eod

    def health(self, x: np.ndarray) -> np.ndarray:
        return 1.0 - self.event_state(x)[..., 0]


@hookimpl
def missionsim_register_fault_models(register: Any) -> None:
    register("rc_battery", RCBattery)
