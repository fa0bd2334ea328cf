"""The SimPy processes of one mission: vehicle motion, sensor sweeps, health ticks, replanning.

The kernel wires components together; it computes no costs.  All processes share one
``simpy.Environment``; the mission ends when any of them succeeds the ``done`` event with an
outcome (SPEC 2.7).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import simpy

from missionsim.world.geometry import load, traverse

#: Arrival within this of a tick boundary counts as arrival at that boundary.
TIME_EPS = 1e-9


class Vehicle:
    """Drives legs piece by piece and logs the load it applies, for the health ticks."""

    def __init__(self, env: simpy.Environment, grid, start: tuple[float, float]) -> None:
        self.env = env
        self.grid = grid
        self.position = (float(start[0]), float(start[1]))
        # legs: (t0, t1, x0, y0, x1, y1, speed, terrain, load, drive)
        self.legs: list[tuple[float, ...]] = []
        self.path_length = 0.0
        self.terrain_cost = 0.0
        self._cursor = 0
        self._terrain_flat = grid.terrain.reshape(-1)

    def drive(self, target: tuple[float, float], speed: float, fault_model):
        """Process: drive the straight segment to ``target`` at ``speed``."""
        x0, y0 = self.position
        tx, ty = float(target[0]), float(target[1])
        tr = traverse(np.array([x0, y0]), np.array([[tx, ty]]), self.grid.width, self.grid.height)
        keep = tr.length[0] > 0
        lengths = tr.length[0, keep]
        terrains = tr.terrain(self._terrain_flat)[0, keep]
        durations = lengths / speed
        loads = load(terrains, speed)
        drives = fault_model.drive(loads, durations)
        dx, dy = tx - x0, ty - y0
        total = math.hypot(dx, dy)
        done = 0.0
        for length, te, dur, ld, dv in zip(lengths.tolist(), terrains.tolist(),
                                           durations.tolist(), loads.tolist(),
                                           np.broadcast_to(drives, lengths.shape).tolist()):
            t0 = self.env.now
            p0 = self.position
            done += length
            if done < total - 1e-12:
                p1 = (x0 + dx * (done / total), y0 + dy * (done / total))
            else:
                p1 = (tx, ty)
            self.legs.append((t0, t0 + dur, p0[0], p0[1], p1[0], p1[1], speed, te, ld, dv))
            yield self.env.timeout(dur)
            self.position = p1
            self.path_length += length
            self.terrain_cost += te * length

    def drive_between(self, a: float, b: float) -> tuple[float, float]:
        """Drive applied and the time-integral of the load over [a, b]."""
        drive = 0.0
        load_time = 0.0
        legs = self.legs
        while self._cursor < len(legs) and legs[self._cursor][1] <= a:
            self._cursor += 1
        for leg in legs[self._cursor:]:
            t0, t1 = leg[0], leg[1]
            if t0 >= b:
                break
            overlap = min(t1, b) - max(t0, a)
            if overlap > 0 and t1 > t0:
                drive += leg[9] * overlap / (t1 - t0)
                load_time += leg[8] * overlap
        return drive, load_time

    def state_at(self, t: float) -> tuple[float, float, float, float]:
        """Position, speed and terrain of the vehicle at time t.

        The speed and terrain are those of the leg driven just before t (a tick that falls on a
        replanning point reports the leg that ended there); speed 0 once the vehicle stands.
        """
        for leg in reversed(self.legs):
            t0, t1 = leg[0], leg[1]
            if t0 < t <= t1 + TIME_EPS:
                frac = 1.0 if t1 <= t0 else min(1.0, (t - t0) / (t1 - t0))
                x = leg[2] + frac * (leg[4] - leg[2])
                y = leg[3] + frac * (leg[5] - leg[3])
                return x, y, leg[6], leg[7]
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
        drive = sum(leg[9] for leg in self.legs if leg[1] <= t)
        if self.legs:
            leg = self.legs[-1]
            if leg[0] <= t < leg[1]:  # mid-leg: not yet in the totals
                frac = (t - leg[0]) / (leg[1] - leg[0])
                piece = math.hypot(leg[4] - leg[2], leg[5] - leg[3]) * frac
                length += piece
                terrain += leg[7] * piece
                drive += leg[9] * frac
        return length, terrain, drive


class Sensor:
    """Sweeps the terrain around a position on request and updates the belief."""

    def __init__(self, env: simpy.Environment, belief, sensor_range: float) -> None:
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

    def _run(self):
        while True:
            position, reply = yield self.requests.get()
            new = self.belief.sweep(position, self.sensor_range)
            self.sweeps += 1
            reply.succeed(new)


class HealthMonitor:
    """One health tick every ``dt``: truth transition, a measurement, the estimator's update."""

    def __init__(self, env, vehicle, fault_model, prognoser, health_cfg, max_steps: int,
                 rng_truth: np.random.Generator, rng_meas: np.random.Generator, done) -> None:
        self.env = env
        self.vehicle = vehicle
        self.model = fault_model
        self.prognoser = prognoser
        self.dt = float(health_cfg.dt)
        self.mode = health_cfg.measurement
        self.meas_sd = math.sqrt(health_cfg.measurement_var)
        self.max_steps = max_steps
        self.rng_truth = rng_truth
        self.rng_meas = rng_meas
        self.done = done
        self.ticks = 0
        self.arrival: float | None = None  # set by the navigator when the final leg is commanded
        self.truth = max(float(fault_model.initial_mean + math.sqrt(fault_model.initial_var)
                               * rng_truth.standard_normal()), float(fault_model.floor))
        self.rows: list[tuple[float, ...]] = []
        # set when an observer watches the ticks: called with (number, *row[:6], drive, *row[6:])
        self.on_tick: Callable[[tuple], None] | None = None
        self.ready = env.event()
        env.process(self._run())

    def _measure(self) -> float:
        if self.mode == "paper":  # uniform over mu +- 2 sigma of the current estimate (paper VII.C)
            sd = math.sqrt(max(self.prognoser.var, 0.0))
            return float(self.rng_meas.uniform(self.prognoser.mean - 2 * sd, self.prognoser.mean + 2 * sd))
        return float(self.truth + self.meas_sd * self.rng_meas.standard_normal())

    def _record(self, z: float, load_time: float, drive: float) -> None:
        t = self.env.now
        x, y, speed, terrain = self.vehicle.state_at(t)
        row = (t, x, y, speed, terrain, load_time / self.dt, self.truth, z, self.prognoser.mean,
               self.prognoser.var)
        self.rows.append(row)
        if self.on_tick is not None:
            self.on_tick((self.ticks, *row[:6], drive, *row[6:]))

    def phase_and_partial(self) -> tuple[float, float]:
        """Time since the last tick and the drive applied since then."""
        last = self.ticks * self.dt
        drive, _ = self.vehicle.drive_between(last, self.env.now)
        return self.env.now - last, drive

    def _run(self):
        z = self._measure()
        self.prognoser.update(z)
        self._record(z, 0.0, 0.0)
        if self.truth >= self.model.critical:  # the fault was past critical from the start
            self.done.succeed("end_of_life")
        self.ready.succeed()
        if self.done.triggered:
            return
        while True:
            # ticks fall on k * dt exactly (repeated timeouts of dt would drift)
            yield self.env.timeout((self.ticks + 1) * self.dt - self.env.now)
            self.ticks += 1
            now = self.env.now
            drive, load_time = self.vehicle.drive_between(now - self.dt, now)
            self.truth = float(self.model.truth_step(self.truth, drive, self.rng_truth))
            self.prognoser.predict_tick(drive)
            z = self._measure()
            self.prognoser.update(z)
            self._record(z, load_time, drive)
            if self.done.triggered:
                return
            if self.truth >= self.model.critical:
                self.done.succeed("end_of_life")
            elif self.arrival is not None and self.arrival <= now + TIME_EPS:
                self.done.succeed("goal_reached")
            elif self.ticks >= self.max_steps:
                self.done.succeed("step_limit")
            if self.done.triggered:
                return


class Navigator:
    """At every replanning point: sweep, plan, drive to s''; repeat until the goal."""

    def __init__(self, env, vehicle, sensor, health, planner, fault_model, goal, done) -> None:
        self.env = env
        self.vehicle = vehicle
        self.sensor = sensor
        self.health = health
        self.planner = planner
        self.fault_model = fault_model
        self.goal = (float(goal[0]), float(goal[1]))
        self.done = done
        self.plans: list[tuple] = []
        self.infeasible = 0
        # set when an observer watches replans: called with (number, t, position, decision)
        self.on_replan: Callable[[int, float, tuple, object], None] | None = None
        env.process(self._run())

    def _run(self):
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
            self.plans.append((self.env.now, position[0], position[1], d.target[0], d.target[1],
                               d.execute_to[0], d.execute_to[1], d.speed, d.candidates, d.feasible,
                               d.cost, d.plan_time, d.plan_terrain, d.plan_fvar, d.plan_fault_mean,
                               d.plan_fault_var, d.plan_rul,
                               d.plan_rul_censored, d.plan_rul_censored_fraction, d.mode))
            if self.on_replan is not None:
                self.on_replan(len(self.plans) - 1, self.env.now, position, d)
            if d.execute_to == self.goal:
                leg = math.dist(position, self.goal) / d.speed
                self.health.arrival = self.env.now + leg
            yield self.env.process(self.vehicle.drive(d.execute_to, d.speed, self.fault_model))
            if self.vehicle.position == self.goal:
                return
