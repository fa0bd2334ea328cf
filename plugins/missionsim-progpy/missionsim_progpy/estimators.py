"""ProgPy's own state estimators and predictor as missionsim prognosers
(``prognosis.method = "progpy_ukf"`` or ``"progpy_pf"``, with ``fault.model = "progpy"``).

Estimation runs ``progpy.state_estimators.UnscentedKalmanFilter`` or ``ParticleFilter`` on a
ProgPy model built like the mission's (the same class and ``fault.parameters``) with ProgPy's
``process_noise`` = ``fault.process_noise`` and ``measurement_noise`` = the measurement's
standard deviations.  Each health tick is one ``estimate(t, u, z)``: ProgPy's predict to t under
the tick's mean input, then its update with the tick's measured outputs.  Prediction runs
``progpy.predictors.MonteCarlo`` along every candidate plan, one ``predict`` per plan, with
``prognosis.particles`` samples of the estimate (the particle filter's own particles), to the
plan's end or the failure event; the future loading of tick t of a plan is its mean input,
drive / dt.

ProgPy draws every random number (process noise, particle resampling, samples of a Gaussian)
from numpy's global generator; these prognosers seed it from the mission's own generator
before each call into ProgPy, so that a mission is reproducible (and, in a campaign, does not
depend on what ran before it in the same worker).

Cost: ProgPy's predictor simulates every sample of every plan in Python, one ``next_state``
call per sample and tick: a replan of P plans of T ticks with S samples costs P x S x T model
calls (some 20 us each for BatteryCircuit), against one vectorised call per tick for
missionsim's own filters (bench/progpy_speed.py measures both; docs/performance.md).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from missionsim.contracts import Prediction
from missionsim.health.particle import particle_statistics
from missionsim.params import Param, param_values, plain

#: a floor on the filters' covariances, relative to each state's typical size: ProgPy's UKF
#: takes a Cholesky factor of P, which an exactly known state (no initial or process noise)
#: would make singular
JITTER = 1e-6


def _seed_global(rng: np.random.Generator) -> None:
    """Seed numpy's global generator (ProgPy's) from the mission's generator."""
    np.random.seed(int(rng.integers(2 ** 32)))


class _ProgPyPrognoser:
    """What the two ProgPy prognosers share: the noisy ProgPy model, the tick clock, the
    Monte Carlo prediction."""

    name = ""
    uses_particles = True

    def __init__(self, fault_model: Any, scenario: Any) -> None:
        from missionsim_progpy.model import ProgPyModel, build

        if not isinstance(fault_model, ProgPyModel):
            raise TypeError(f"prognosis.method = {self.name!r} needs fault.model = \"progpy\"")
        self.model = fault_model
        self.prognosis = scenario.prognosis
        self.dt = float(scenario.health.dt)
        self.risk = float(scenario.prognosis.risk)
        self.samples = int(scenario.prognosis.particles)
        var = fault_model.measurement_var
        n_z = len(fault_model.outputs)
        self.measurement_var = (np.full(n_z, float(scenario.health.measurement_var))
                                if var is None else np.asarray(var, dtype=float))
        base = build(str(fault_model.config["progpy_model"]), fault_model.config["parameters"])
        params = plain(fault_model.config["parameters"])
        params["process_noise"] = dict(zip(fault_model.states,
                                           fault_model.process_noise.tolist()))
        params["measurement_noise"] = dict(zip(fault_model.outputs,
                                               np.sqrt(self.measurement_var).tolist()))
        #: the ProgPy model the estimator and the predictor run: the mission's, with noise
        self.progpy = type(base)(**params)
        self.t = 0.0
        self.u = self._inputs(fault_model.idle_current * self.dt)
        self.seed(np.random.default_rng(np.random.SeedSequence([int(scenario.seed), 7])))

    @staticmethod
    def check_scenario(scenario: Any, registry: Any) -> tuple[str, str] | None:
        if scenario.fault.model != "progpy":
            return ("prognosis.method", f"{scenario.prognosis.method!r} estimates with ProgPy's "
                    "own filters and needs fault.model = \"progpy\", got "
                    f"{scenario.fault.model!r}")
        return None

    def seed(self, rng: np.random.Generator) -> None:
        self.rng = rng
        _seed_global(rng)
        self.estimator = self._estimator()

    def _inputs(self, drive: float) -> Any:
        u = np.asarray(self.model.tick_inputs(np.asarray(drive, dtype=float), self.dt))
        return self.progpy.InputContainer(dict(zip(self.model.inputs, u.reshape(-1).tolist())))

    def _estimator(self) -> Any:
        raise NotImplementedError

    def _state_samples(self) -> np.ndarray:
        """Equally weighted samples (S, n_x) of the current estimate."""
        raise NotImplementedError

    @property
    def mean(self) -> float:
        return float(np.mean(self.model.health(self._state_samples())))

    @property
    def var(self) -> float:
        return float(np.var(self.model.health(self._state_samples())))

    @property
    def state_mean(self) -> np.ndarray:
        return self._state_samples().mean(axis=0)

    def predict_tick(self, drive: float) -> None:
        self.u = self._inputs(drive)
        self.t += self.dt

    def update(self, measurement: Any) -> None:
        z = np.broadcast_to(np.asarray(measurement, dtype=float), (len(self.model.outputs),))
        _seed_global(self.rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.estimator.estimate(self.t, self.u,
                                    self.progpy.OutputContainer(dict(zip(self.model.outputs,
                                                                         z.tolist()))))

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        """ProgPy's MonteCarlo along each plan: end-of-plan health and event ticks."""
        from progpy.predictors import MonteCarlo
        from progpy.uncertain_data import UnweightedSamples

        drives = np.atleast_2d(np.asarray(drives, dtype=float))
        n_ticks = np.asarray(n_ticks, dtype=np.int64)
        n = drives.shape[0]
        pm = self.progpy
        mc = MonteCarlo(pm)
        start = self._state_samples()
        state = UnweightedSamples([pm.StateContainer(dict(zip(self.model.states, row)))
                                   for row in start.tolist()], _type=pm.StateContainer)
        health = np.empty((n, start.shape[0]))
        first = np.full((n, start.shape[0]), -1, dtype=np.int64)
        for k in range(n):
            ticks = max(int(n_ticks[k]), 1)
            currents = self.model.tick_inputs(drives[k, :ticks], self.dt).reshape(ticks, -1)
            health[k], first[k] = self._predict_plan(mc, state, currents, ticks)
        return particle_statistics(health, first, self.risk, float(self.model.critical))

    def _predict_plan(self, mc: Any, state: Any, currents: np.ndarray,
                      ticks: int) -> tuple[np.ndarray, np.ndarray]:
        pm, t0, dt = self.progpy, self.t, self.dt
        names = list(self.model.inputs)
        containers = [pm.InputContainer(dict(zip(names, row))) for row in currents.tolist()]

        def load(t: float, x: Any = None) -> Any:
            return containers[min(max(int(math.floor((t - t0) / dt)), 0), ticks - 1)]

        _seed_global(self.rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = mc.predict(state, load, dt=dt, t0=t0, horizon=ticks * dt,
                                events=[self.model.event], save_freq=ticks * dt,
                                save_pts=[t0 + ticks * dt], n_samples=len(state))
        toe = result.time_of_event
        finals = toe.final_state[self.model.event]
        n_s = len(state)
        x_end = np.empty((n_s, len(self.model.states)))
        first = np.full(n_s, -1, dtype=np.int64)
        for j in range(n_s):
            t_event = toe[j][self.model.event]
            x = finals[j] if t_event is not None else result.states[j][-1]
            x_end[j] = [float(x[s]) for s in self.model.states]
            if t_event is not None:
                first[j] = max(int(round((t_event - t0) / dt)), 1)
        return self.model.health(x_end), first


class ProgPyUKFPrognoser(_ProgPyPrognoser):
    """ProgPy's unscented Kalman filter; ProgPy's MonteCarlo predictor on samples of it."""

    name = "progpy_ukf"
    params = {
        "ukf_alpha": Param(1.0, "spread alpha of ProgPy's UKF sigma points", gt=0.0),
        "ukf_beta": Param(0.0, "covariance weight beta of the centre sigma point", ge=0.0),
        "ukf_kappa": Param(-1.0, "secondary scaling kappa of the sigma points (ProgPy's "
                           "default -1)"),
    }

    def _estimator(self) -> Any:
        from progpy.state_estimators import UnscentedKalmanFilter
        from progpy.uncertain_data import MultivariateNormalDist

        m = self.model
        mean, cov = m.initialize()
        floor = np.diag((JITTER * m.state_scale) ** 2)
        x0 = MultivariateNormalDist(list(m.states), mean, cov + floor)
        p = param_values(self.prognosis, self.params)
        n_x = len(m.states)
        kappa = float(p["ukf_kappa"]) if float(p["ukf_kappa"]) > -n_x else 3.0 - n_x
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return UnscentedKalmanFilter(self.progpy, x0, Q=m.process_cov(self.dt) + floor,
                                         R=np.diag(self.measurement_var),
                                         alpha=float(p["ukf_alpha"]),
                                         beta=float(p["ukf_beta"]), kappa=kappa, t0=-1e-10)

    def _state_samples(self) -> np.ndarray:
        x = self.estimator.x
        mean = np.array([float(x.mean[s]) for s in self.model.states])
        cov = np.asarray(x.cov, dtype=float)
        if not hasattr(self, "_samples_at") or self._samples_at != (self.t, mean.tobytes()):
            floor = np.diag((JITTER * self.model.state_scale) ** 2)
            sd = np.linalg.cholesky(0.5 * (cov + cov.T) + floor)
            self._samples = mean + self.rng.standard_normal((self.samples, mean.size)) @ sd.T
            self._samples_at = (self.t, mean.tobytes())
        return self._samples

    @property
    def mean(self) -> float:
        x = self.estimator.x
        return float(self.model.health(np.array([float(x.mean[s]) for s in self.model.states])))


class ProgPyPFPrognoser(_ProgPyPrognoser):
    """ProgPy's particle filter (``prognosis.particles`` particles); ProgPy's MonteCarlo
    predictor on its particles."""

    name = "progpy_pf"
    params: dict[str, Param] = {}

    def _estimator(self) -> Any:
        from progpy.state_estimators import ParticleFilter
        from progpy.uncertain_data import MultivariateNormalDist

        m = self.model
        mean, cov = m.initialize()
        floor = np.diag((JITTER * m.state_scale) ** 2)
        x0 = MultivariateNormalDist(list(m.states), mean, cov + floor)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return ParticleFilter(self.progpy, x0, num_particles=self.samples, t0=-1e-10,
                                  measurement_noise=dict(zip(m.outputs,
                                                             np.sqrt(self.measurement_var))))

    def _state_samples(self) -> np.ndarray:
        x = self.estimator.x
        return np.array([[float(p[s]) for s in self.model.states] for p in x])
