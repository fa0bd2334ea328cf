"""The SimPy processes of one mission: vehicle motion, sensor sweeps, health ticks, replanning.

The kernel wires components together; it computes no costs.  All processes share one
``simpy.Environment``; the mission ends when any of them succeeds the ``done`` event with an
outcome (docs/reference.md §2.7).  What they record are the named tuples of
:mod:`missionsim.kernel.records`: the vehicle's legs, the health monitor's step rows and the
navigator's plan rows.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Generator
from typing import Any

import numpy as np
import simpy

from missionsim.kernel.noise import Normals
from missionsim.kernel.records import Leg, PlanRow, StepRow, new_leg, new_step_row
from missionsim.world.geometry import MIN_PIECE, ON_LINE, leg_pieces

#: Arrival within this of a tick boundary counts as arrival at that boundary.
TIME_EPS = 1e-9


class Vehicle:
    """Drives legs piece by piece and logs the load it applies, for the health ticks.

    A leg's ``drive`` is the planner's fault model's; with a separate ``truth_model`` (a
    scenario's ``[truth]``), the truth's drive of each leg is kept beside it
    (:meth:`truth_drive_between`)."""

    def __init__(self, env: simpy.Environment, grid: Any, start: tuple[float, float],
                 truth_model: Any = None) -> None:
        self.env = env
        self.grid = grid
        self.position = (float(start[0]), float(start[1]))
        self.legs: list[Leg] = []
        self.truth_model = truth_model
        self.truth_drives: list[float] = []  # one per leg, with a truth_model
        self.path_length = 0.0
        self.terrain_cost = 0.0
        self._cursor = 0
        self._terrain_flat = grid.terrain.reshape(-1)

    def drive(self, target: tuple[float, float], speed: float,
              fault_model: Any) -> Generator[simpy.Event, Any, None]:
        """Process: drive the straight segment to ``target`` at ``speed``."""
        x0, y0 = self.position
        tx, ty = float(target[0]), float(target[1])
        lengths, terrains, durations, loads = leg_pieces(
            x0, y0, tx, ty, self.grid.width, self.grid.height, self._terrain_flat, float(speed),
            MIN_PIECE, ON_LINE)
        drives = _per_piece(fault_model.drive(loads, durations), lengths)
        if self.truth_model is not None:
            self.truth_drives += _per_piece(self.truth_model.drive(loads, durations), lengths)
        dx, dy = tx - x0, ty - y0
        total = math.hypot(dx, dy)
        done = 0.0
        env, append = self.env, self.legs.append
        for length, te, dur, ld, dv in zip(lengths.tolist(), terrains.tolist(),
                                           durations.tolist(), loads.tolist(), drives):
            t0 = env.now
            p0 = self.position
            done += length
            if done < total - 1e-12:
                p1 = (x0 + dx * (done / total), y0 + dy * (done / total))
            else:
                p1 = (tx, ty)
            append(new_leg((t0, t0 + dur, p0[0], p0[1], p1[0], p1[1], speed, te, ld, dv)))
            yield env.timeout(dur)
            self.position = p1
            self.path_length += length
            self.terrain_cost += te * length

    def drive_between(self, a: float, b: float) -> tuple[float, float]:
        """Drive applied and the time-integral of the load over [a, b]."""
        drive = 0.0
        load_time = 0.0
        legs = self.legs
        while self._cursor < len(legs) and legs[self._cursor].t1 <= a:
            self._cursor += 1
        for leg in legs[self._cursor:]:
            t0, t1, *_, leg_load, leg_drive = leg  # a Leg (unpacked: this runs every tick)
            if t0 >= b:
                break
            overlap = min(t1, b) - max(t0, a)
            if overlap > 0 and t1 > t0:
                drive += leg_drive * overlap / (t1 - t0)
                load_time += leg_load * overlap
        return drive, load_time

    def truth_drive_between(self, a: float, b: float) -> float:
        """The truth model's drive over [a, b], after :meth:`drive_between` of the same
        interval (which moved the cursor to the first leg that ends after ``a``)."""
        drive = 0.0
        for k in range(self._cursor, len(self.legs)):
            t0, t1 = self.legs[k].t0, self.legs[k].t1
            if t0 >= b:
                break
            overlap = min(t1, b) - max(t0, a)
            if overlap > 0 and t1 > t0:
                drive += self.truth_drives[k] * overlap / (t1 - t0)
        return drive

    def state_at(self, t: float) -> tuple[float, float, float, float]:
        """Position, speed and terrain of the vehicle at time t.

        The speed and terrain are those of the leg driven just before t (a tick that falls on a
        replanning point reports the leg that ended there); speed 0 once the vehicle stands.
        """
        for leg in reversed(self.legs):
            t0, t1, x0, y0, x1, y1, speed, terrain, _, _ = leg  # a Leg (this runs every tick)
            if t0 < t <= t1 + TIME_EPS:
                frac = 1.0 if t1 <= t0 else min(1.0, (t - t0) / (t1 - t0))
                return x0 + frac * (x1 - x0), y0 + frac * (y1 - y0), speed, terrain
            if t1 < t:
                break
        x, y = self.position
        i = min(max(int(math.floor(x)), 0), self.grid.width - 1)
        j = min(max(int(math.floor(y)), 0), self.grid.height - 1)
        return x, y, 0.0, float(self.grid.terrain[j, i])

    def driven(self, t: float) -> tuple[float, float, float]:
        """Path length, terrain cost and damage drive applied up to time t (a leg still under
        way counts for the part already driven)."""
        length, terrain = self.path_length, self.terrain_cost
        drive = sum(leg.drive for leg in self.legs if leg.t1 <= t)
        if self.legs:
            leg = self.legs[-1]
            if leg.t0 <= t < leg.t1:  # mid-leg: not yet in the totals
                frac = (t - leg.t0) / (leg.t1 - leg.t0)
                piece = math.hypot(leg.x1 - leg.x0, leg.y1 - leg.y0) * frac
                length += piece
                terrain += leg.terrain * piece
                drive += leg.drive * frac
        return length, terrain, drive


def _per_piece(drive: Any, lengths: np.ndarray) -> list[float]:
    """A fault model's drive of a leg's pieces as one float per piece (a scalar broadcast)."""
    drive = np.asarray(drive, dtype=float)
    if drive.shape != lengths.shape:
        drive = np.broadcast_to(drive, lengths.shape)
    return drive.tolist()


class Sensor:
    """Sweeps the terrain around a position on request and updates the belief."""

    def __init__(self, env: simpy.Environment, belief: Any, sensor_range: float) -> None:
        self.env = env
        self.belief = belief
        self.sensor_range = sensor_range
        self.requests: simpy.Store = simpy.Store(env)
        self.sweeps = 0
        env.process(self._run())

    def sweep(self, position: tuple[float, float]) -> simpy.Event:
        """Ask for a sweep at ``position``; the returned event fires once the belief is updated."""
        reply = self.env.event()
        self.requests.put((position, reply))
        return reply

    def _run(self) -> Generator[simpy.Event, Any, None]:
        while True:
            position, reply = yield self.requests.get()
            new = self.belief.sweep(position, self.sensor_range)
            self.sweeps += 1
            reply.succeed(new)


class HealthMonitor:
    """One health tick every ``dt``: truth transition, a measurement, the estimator's update.

    The truth moves by ``truth_model`` (a scenario's ``[truth]``: the same law with other
    parameters) under its own drive of the legs; the prognoser gets the planner's model's
    drive, as without ``[truth]``."""

    def __init__(self, env: simpy.Environment, vehicle: Vehicle, fault_model: Any,
                 prognoser: Any, health_cfg: Any, max_steps: int, rng_truth: np.random.Generator,
                 rng_meas: np.random.Generator, done: simpy.Event,
                 truth_model: Any = None) -> None:
        self.env = env
        self.vehicle = vehicle
        self.model = fault_model
        #: the ground truth's fault model: the scenario's own, or [truth]'s second instance
        self.truth_model = fault_model if truth_model is None else truth_model
        self.prognoser = prognoser
        self.dt = float(health_cfg.dt)
        self.mode = health_cfg.measurement
        self.meas_sd = math.sqrt(health_cfg.measurement_var)
        self.max_steps = max_steps
        self.rng_truth: Any = rng_truth
        self.rng_meas: Any = rng_meas
        if self._scalar_noise():  # every draw is known: take them in blocks (kernel.noise)
            self.rng_meas = Normals(rng_meas) if self.mode == "gaussian" else rng_meas
            paris = sys.modules.get("missionsim.health.paris")  # not imported: not the law
            if paris is not None and type(self.truth_model) is paris.ParisLaw:
                self.rng_truth = Normals(rng_truth)  # its truth_step: one normal(0, sd) a tick
        self.done = done
        self.ticks = 0
        self._arrival: float | None = None  # when the final leg ends (expect_arrival)
        self.truth = self._initial_truth()
        self.rows: list[StepRow] = []
        # set when an observer watches the ticks: called with (number, row, drive)
        self.on_tick: Callable[[int, StepRow, float], None] | None = None
        self.ready = env.event()
        env.process(self._run())

    def _scalar_noise(self) -> bool:
        """Whether the monitor draws its noise as the scalars :meth:`_initial_truth` and
        :meth:`_measure` do here (a subclass that draws otherwise says False)."""
        return True

    def _initial_truth(self) -> float:
        truth = self.truth_model
        return max(float(truth.initial_mean + math.sqrt(truth.initial_var)
                         * self.rng_truth.standard_normal()), float(truth.floor))

    def _advance_truth(self, now: float, drive: float) -> None:
        """The truth's transition over the tick that ends at ``now`` under ``drive``."""
        if self.truth_model is self.model:
            self.truth = float(self.model.truth_step(self.truth, drive, self.rng_truth))
        else:  # [truth]: the truth's own drive and transition
            true_drive = self.vehicle.truth_drive_between(now - self.dt, now)
            self.truth = float(self.truth_model.truth_step(self.truth, true_drive,
                                                           self.rng_truth))

    def _failed(self) -> bool:
        return self.truth >= self.model.critical

    def _measure(self) -> Any:
        if self.mode == "paper":  # uniform over mu +- 2 sigma of the current estimate (paper VII.C)
            sd = math.sqrt(max(self.prognoser.var, 0.0))
            return float(self.rng_meas.uniform(self.prognoser.mean - 2 * sd, self.prognoser.mean + 2 * sd))
        return float(self.truth + self.meas_sd * self.rng_meas.standard_normal())

    def _record(self, z: float, load_time: float, drive: float) -> None:
        t = self.env.now
        x, y, speed, terrain = self.vehicle.state_at(t)
        row = new_step_row((t, x, y, speed, terrain, load_time / self.dt, self.truth, z,
                            self.prognoser.mean, self.prognoser.var))
        self.rows.append(row)
        if self.on_tick is not None:
            self.on_tick(self.ticks, row, drive)

    @property
    def arrival(self) -> float | None:
        """When the vehicle reaches the goal, once the navigator has commanded the final leg."""
        return self._arrival

    def expect_arrival(self, t: float) -> None:
        """The navigator's word that the leg it commanded ends at the goal at time ``t``: the
        first tick at or after ``t`` ends the mission with ``goal_reached``."""
        self._arrival = t

    def phase_and_partial(self) -> tuple[float, float]:
        """Time since the last tick and the drive applied since then."""
        last = self.ticks * self.dt
        drive, _ = self.vehicle.drive_between(last, self.env.now)
        return self.env.now - last, drive

    def _run(self) -> Generator[simpy.Event, Any, None]:
        z = self._measure()
        self.prognoser.update(z)
        self._record(z, 0.0, 0.0)
        if self._failed():  # the fault was past critical from the start
            self.done.succeed("end_of_life")
        self.ready.succeed()
        if self.done.triggered:
            return
        # what every tick reads, looked up once (none of it changes during a mission)
        env, dt, done, prognoser = self.env, self.dt, self.done, self.prognoser
        timeout, drive_between = env.timeout, self.vehicle.drive_between
        advance, measure, record, failed = (self._advance_truth, self._measure, self._record,
                                            self._failed)
        while True:
            # ticks fall on k * dt exactly (repeated timeouts of dt would drift)
            yield timeout((self.ticks + 1) * dt - env.now)
            self.ticks += 1
            now = env.now
            drive, load_time = drive_between(now - dt, now)
            advance(now, drive)
            prognoser.predict_tick(drive)
            z = measure()
            prognoser.update(z)
            record(z, load_time, drive)
            if done.triggered:
                return
            if failed():
                done.succeed("end_of_life")
            elif self._arrival is not None and self._arrival <= now + TIME_EPS:
                done.succeed("goal_reached")
            elif self.ticks >= self.max_steps:
                done.succeed("step_limit")
            if done.triggered:
                return


class StateMonitor(HealthMonitor):
    """The health monitor of a model given as its equations (several states measured
    through outputs, :class:`missionsim.contracts.HealthModel`).

    The true state moves by the model's noisy step (``noisy_step`` when the model draws its
    own noise) under the tick's inputs, ``tick_inputs(drive, dt)``; the measurement is the
    outputs plus N(0, the outputs' measurement variances); the prognoser is updated with the
    output vector.  The step row's ``fault_true`` is the true health indicator and its
    ``measurement`` NaN; :attr:`extra_columns` (``state.*`` at the end of each tick, the
    tick's ``input.*`` and the measured ``output.*``) come with every row in
    :attr:`extra_rows`.  The mission fails when the health indicator reaches the model's
    critical value or an event's threshold is met.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        from missionsim.health import equations

        self._equations = equations
        model = args[2]
        health_cfg = args[4]
        self.state_names = tuple(model.states)
        self.input_names = tuple(model.inputs)
        self.output_names = tuple(model.outputs)
        self.extra_columns = ([f"state.{n}" for n in self.state_names]
                              + [f"input.{n}" for n in self.input_names]
                              + [f"output.{n}" for n in self.output_names])
        self.extra_rows: list[tuple[float, ...]] = []
        self._meas_sd = np.sqrt(equations.measurement_variances(model, health_cfg))
        self._u = np.zeros(len(self.input_names))
        self._z = np.zeros(len(self.output_names))
        super().__init__(*args, **kwargs)

    def _scalar_noise(self) -> bool:
        return False  # states and outputs draw arrays

    def _initial_truth(self) -> float:
        mean, cov = self.truth_model.initialize()
        mean = np.asarray(mean, dtype=float).reshape(-1)
        cov = np.asarray(cov, dtype=float)
        draw = mean + (np.linalg.cholesky(cov + 1e-300 * np.eye(mean.size)) @
                       self.rng_truth.standard_normal(mean.size) if np.any(cov) else 0.0)
        self.x = np.asarray(self.truth_model.apply_limits(draw), dtype=float)
        return float(self.truth_model.health(self.x))

    def _advance_truth(self, now: float, drive: float) -> None:
        if self.truth_model is not self.model:  # [truth]: the truth's own drive
            drive = self.vehicle.truth_drive_between(now - self.dt, now)
        model = self.truth_model
        self._u = np.asarray(model.tick_inputs(np.asarray(float(drive)), self.dt), dtype=float)
        self.x = self._equations.noisy_step(model, self.x, self._u, self.dt, self.rng_truth)
        self.truth = float(model.health(self.x))

    def _failed(self) -> bool:
        return bool(self.truth >= self.model.critical
                    or np.any(self.truth_model.threshold_met(self.x)))

    def _measure(self) -> Any:
        out = np.asarray(self.truth_model.output(self.x), dtype=float).reshape(-1)
        self._z = out + self._meas_sd * self.rng_meas.standard_normal(out.size)
        return self._z

    def _record(self, z: Any, load_time: float, drive: float) -> None:
        super()._record(math.nan, load_time, drive)
        self.extra_rows.append((*self.x.tolist(), *self._u.tolist(), *self._z.tolist()))


class Navigator:
    """At every replanning point: sweep, plan, drive to s''; repeat until the goal."""

    def __init__(self, env: simpy.Environment, vehicle: Vehicle, sensor: Sensor,
                 health: HealthMonitor, planner: Any, fault_model: Any,
                 goal: tuple[float, float], done: simpy.Event) -> None:
        self.env = env
        self.vehicle = vehicle
        self.sensor = sensor
        self.health = health
        self.planner = planner
        self.fault_model = fault_model
        self.goal = (float(goal[0]), float(goal[1]))
        self.done = done
        self.plans: list[PlanRow] = []
        #: the chosen plan's draws of its end fault at each replan (None: Gaussian)
        self.plan_samples: list[np.ndarray | None] = []
        self.infeasible = 0
        # set when an observer watches replans: called with (number, t, position, decision)
        self.on_replan: Callable[[int, float, tuple, object], None] | None = None
        env.process(self._run())

    def _run(self) -> Generator[simpy.Event, Any, None]:
        yield self.health.ready
        while not self.done.triggered:
            position = self.vehicle.position
            yield self.sensor.sweep(position)
            phase, partial = self.health.phase_and_partial()
            decision = self.planner.step(position, self.sensor.belief, phase, partial)
            if decision is None:
                if not self.done.triggered:
                    self.done.succeed("no_route")
                return
            if decision.feasible == 0:
                self.infeasible += 1
            d = decision
            self.plans.append(PlanRow.of(self.env.now, position, d))
            self.plan_samples.append(d.plan_samples)
            if self.on_replan is not None:
                self.on_replan(len(self.plans) - 1, self.env.now, position, d)
            if d.execute_to == self.goal:
                leg = math.dist(position, self.goal) / d.speed
                self.health.expect_arrival(self.env.now + leg)
            yield self.env.process(self.vehicle.drive(d.execute_to, d.speed, self.fault_model))
            if self.vehicle.position == self.goal:
                return
