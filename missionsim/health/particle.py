"""Particle-filter estimation and prognosis of a scalar fault (``prognosis.method = "particle"``).

Estimation: a bootstrap particle filter.  Each health tick moves every particle through the fault
model's truth transition; each measurement z reweights them by N(z; f, R) (R =
``health.measurement_var``) and, when the effective sample size falls below
``resample_threshold`` x N, resamples them systematically.

Prognosis: every particle is run along every candidate plan at once, vectorised over plans x
particles, with *common random numbers*: the process noise of tick t of particle i is the same
for all plans, so plans are compared on the same futures and only N x T normals are drawn per
replan.  The end-of-plan fault of each plan is then an empirical distribution of N values:
FVaR_alpha is its empirical alpha-quantile, CVaR_alpha its upper-tail mean, and the RUL is a
distribution over particles of the first tick at which each reaches the critical fault; particles
that never do within the plan are *censored* (kept, with tick -1), not dropped.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from missionsim.health import equations
from missionsim.health import filter_kernels as loops
from missionsim.health.base import Prediction, hold
from missionsim.health.equations import warn_old_name
from missionsim.health.protocols import (
    CompiledParticles,
    compiled_equation,
    implements,
    uses_kernel,
)
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: N positions (u + i) / N with one uniform offset u from ``rng``.

    The same indexes as ``filterpy.monte_carlo.systematic_resample`` for the same offset (tests
    compare them); filterpy draws u from numpy's global generator, so missionsim draws it from
    the mission's own generator and finds the positions by binary search.
    """
    n = weights.size
    positions = (rng.random() + np.arange(n)) / n
    cumulative = np.cumsum(weights)
    cumulative[-1] = max(cumulative[-1], 1.0)  # guard the last position against rounding
    return np.searchsorted(cumulative, positions, side="right").astype(np.intp)


def particle_predict_reference(model: Any, particles: np.ndarray, drives: np.ndarray,
                               n_ticks: np.ndarray, noise: np.ndarray,
                               critical: float) -> tuple[np.ndarray, np.ndarray]:
    """Run every particle along every plan: plain numpy, one step per tick, for any fault model.

    ``drives`` (n, T) and ``n_ticks`` (n,) as in :meth:`Prognoser.predict`; ``noise`` (T, N) is the
    process noise of each tick and particle, common to all plans; every step is held at the model's
    floor, as ``truth_step`` is.  Returns the end-of-plan faults
    (n, N) and the first tick (1-based) at which each particle reaches ``critical``, -1 if never.
    """
    drives = np.atleast_2d(np.asarray(drives, dtype=float))
    n_ticks = np.asarray(n_ticks, dtype=np.int64)
    n, horizon = drives.shape
    order = np.argsort(-n_ticks, kind="stable")  # the plans still running form a prefix
    counts = n_ticks[order]
    f = np.repeat(np.asarray(particles, dtype=float)[None, :], n, axis=0)
    first = np.full(f.shape, -1, dtype=np.int64)
    d = drives[order]
    for t in range(min(horizon, int(counts.max(initial=0)))):
        m = int(np.searchsorted(-counts, -t, side="left"))  # plans with n_ticks > t
        f[:m] = hold(model.mean_step(f[:m], d[:m, t:t + 1]) + noise[t][None, :], model.floor)
        hit = (first[:m] < 0) & (f[:m] >= critical)
        first[:m][hit] = t + 1
    out_f = np.empty_like(f)
    out_first = np.empty_like(first)
    out_f[order] = f
    out_first[order] = first
    return out_f, out_first


def reweight(pf: Any, neg_loglik: np.ndarray) -> None:
    """A bootstrap particle filter's measurement step: multiply ``pf.weights`` by
    exp(-``neg_loglik``) of each particle and normalise; resample ``pf.particles``
    systematically when the effective sample size falls below ``pf.threshold`` x ``pf.n``.
    Shared by the scalar and the state particle filters."""
    logw = np.log(np.maximum(pf.weights, 1e-300)) - neg_loglik
    w = np.exp(logw - logw.max())
    w /= w.sum()
    if 1.0 / float(w @ w) < pf.threshold * pf.n:
        pf.particles = pf.particles[systematic_resample(w, pf.rng)]
        w = np.full(pf.n, 1.0 / pf.n)
        pf.resamples += 1
        pf._uniform = True
    else:
        pf._uniform = False
    pf.weights = w


def equal_weight_particles(pf: Any) -> np.ndarray:
    """A particle filter's particles as an equally weighted sample (resampled if weighted)."""
    if pf._uniform:
        return pf.particles
    return pf.particles[systematic_resample(pf.weights, pf.rng)]


def sample_cvar(samples: np.ndarray, fvar: np.ndarray, risk: float) -> np.ndarray:
    """CVaR_risk of equally weighted draws (n, S) with their risk-quantile ``fvar`` (n,):
    FVaR + E[(f - FVaR)+] / (1 - risk) (Rockafellar-Uryasev, exact for the empirical
    distribution)."""
    return fvar + np.maximum(samples - fvar[:, None], 0.0).mean(axis=1) / (1.0 - risk)


def particle_statistics(f_end: np.ndarray, first: np.ndarray, risk: float,
                        critical: float) -> Prediction:
    """The :class:`Prediction` of equally weighted end-of-plan particles (n, N).

    FVaR: the empirical risk-quantile (the ceil(risk N)-th smallest value); CVaR: FVaR + E[(f -
    FVaR)+] / (1 - risk) (Rockafellar-Uryasev, exact for the empirical distribution); RUL: the
    tick by which a fraction 1 - risk of the particles has reached ``critical`` (so that the
    risk-quantile has reached it), -1 when fewer did within the plan.
    """
    n_particles = f_end.shape[1]
    k = min(max(math.ceil(risk * n_particles - 1e-9), 1), n_particles) - 1
    fvar = np.partition(f_end, k, axis=1)[:, k]
    cvar = sample_cvar(f_end, fvar, risk)
    censored = first < 0
    j = n_particles - (k + 1)  # index of the (N - ceil(risk N) + 1)-th earliest failure
    never = np.iinfo(np.int64).max
    passage = np.where(censored, never, first)
    rul = np.partition(passage, j, axis=1)[:, j]
    rul = np.where(rul == never, -1, rul).astype(np.int64)
    return Prediction(mean=f_end.mean(axis=1), var=f_end.var(axis=1), fvar=fvar, rul_ticks=rul,
                      cvar=cvar, exceed=(f_end >= critical).mean(axis=1),
                      censored_fraction=censored.mean(axis=1), rul_samples=first,
                      samples=f_end)


class ParticlePrognoser:
    """Bootstrap particle filter with vectorised particle prognosis (``particles`` particles)."""

    name = "particle"
    #: its memory grows with prognosis.particles (bounded by limits.max_particle_states)
    uses_particles = True
    params = {
        "resample_threshold": Param(0.5, "resample when the effective sample size falls below "
                                    "this fraction of the particles", gt=0.0, le=1.0),
    }

    def __new__(cls, fault_model: Any = None, scenario: Any = None) -> Any:
        """A model given as its equations (several states) gets the :class:`StateParticles`."""
        # (without arguments: copy and pickle make the instance, then set its state)
        if cls is ParticlePrognoser and fault_model is not None and equations.has_states(fault_model):
            return StateParticles(fault_model, scenario)
        return super().__new__(cls)

    def __init__(self, fault_model: Any, scenario: Any) -> None:
        self.model = fault_model
        #: the filter's compiled loop runs over the model's compiled mean_step when it applies
        #: to the model; a model's own particle_predict (deprecated) when it has one
        self.compiled = compiled_equation(fault_model, "mean_step") is not None
        self.old_kernel = (not self.compiled and implements(fault_model, CompiledParticles)
                           and uses_kernel(fault_model, "particle_predict"))
        if self.old_kernel:
            warn_old_name(fault_model, "particle_predict", "declare compiled_equations instead")
        self.n = int(scenario.prognosis.particles)
        self.risk = float(scenario.prognosis.risk)
        self.measurement_var = float(scenario.health.measurement_var)
        self.threshold = float(param_values(scenario.prognosis, self.params)["resample_threshold"])
        self.resamples = 0
        # a standalone default; a mission reseeds it from its own noise seed (see seed())
        self.seed(np.random.default_rng(np.random.SeedSequence([int(scenario.seed), 2])))

    def seed(self, rng: np.random.Generator) -> None:
        """Take ``rng`` for every draw and start from the fault model's initial distribution."""
        self.rng = rng
        m = self.model
        self.particles = hold(m.initial_mean + math.sqrt(m.initial_var)
                              * rng.standard_normal(self.n), m.floor)
        self.weights = np.full(self.n, 1.0 / self.n)
        self._uniform = True

    @property
    def mean(self) -> float:
        return float(self.weights @ self.particles)

    @property
    def var(self) -> float:
        d = self.particles - self.mean
        return float(self.weights @ (d * d))

    def predict_tick(self, drive: float) -> None:
        self.particles = np.asarray(self.model.truth_step(self.particles, drive, self.rng),
                                    dtype=float)

    def update(self, measurement: float) -> None:
        r = self.particles - measurement
        reweight(self, 0.5 * r * r / self.measurement_var)

    def equal_weight_particles(self) -> np.ndarray:
        """The current particles as an equally weighted sample (resampled if weighted)."""
        return equal_weight_particles(self)

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        drives = np.ascontiguousarray(np.atleast_2d(drives), dtype=np.float64)
        n_ticks = np.ascontiguousarray(n_ticks, dtype=np.int64)
        start = np.ascontiguousarray(self.equal_weight_particles(), dtype=np.float64)
        horizon = max(int(n_ticks.max(initial=0)), 1)
        noise = math.sqrt(self.model.process_var) * self.rng.standard_normal((horizon, self.n))
        critical = float(self.model.critical)
        if self.compiled:
            params = np.ascontiguousarray(self.model.equation_parameters(), dtype=np.float64)
            f_end, first = loops.run_particle_predict(
                self.model.compiled_equations, params, start, drives, n_ticks,
                np.ascontiguousarray(noise), critical, float(self.model.floor))
        elif self.old_kernel:
            f_end, first = self.model.particle_predict(start, drives, n_ticks, noise, critical)
        else:
            f_end, first = particle_predict_reference(self.model, start, drives, n_ticks, noise,
                                                      critical)
        return particle_statistics(f_end, first, self.risk, critical)


@hookimpl
def missionsim_register_prognosers(register: Any) -> None:
    register("particle", ParticlePrognoser)


class StateParticles:
    """The bootstrap particle filter of a health model given as its equations (several states
    measured through outputs, :class:`missionsim.contracts.HealthModel`).

    Estimation: every particle (a state vector) moves by the model's noisy step; a
    measurement z of the outputs reweights them by N(z; output(x), R), R diagonal
    (the outputs' measurement variances); systematic resampling below the effective-size
    threshold.  Prognosis: every particle along every plan at once (n, N, n_x), with common
    random numbers (tick t's noise of particle i is shared by every plan); the health
    indicator's end-of-plan particles give FVaR, CVaR and the RUL exactly as for a scalar fault
    (:func:`particle_statistics`).  With a model that draws its own noise (``noisy_step``),
    the plans are moved by it with the filter's generator, plan by plan of the same draws.
    """

    name = "particle"
    uses_particles = True
    params = ParticlePrognoser.params

    def __init__(self, model: Any, scenario: Any) -> None:
        self.model = model
        self.dt = float(scenario.health.dt)
        self.n = int(scenario.prognosis.particles)
        self.risk = float(scenario.prognosis.risk)
        self.R = equations.measurement_variances(model, scenario.health)
        self.threshold = float(param_values(scenario.prognosis, self.params)["resample_threshold"])
        self.resamples = 0
        self.chol = equations.process_cholesky(model, self.dt)
        self.seed(np.random.default_rng(np.random.SeedSequence([int(scenario.seed), 2])))

    def seed(self, rng: np.random.Generator) -> None:
        """Take ``rng`` for every draw and start from the model's initial distribution."""
        self.rng = rng
        mean, cov = self.model.initialize()
        mean = np.asarray(mean, dtype=float).reshape(-1)
        root = np.linalg.cholesky(np.asarray(cov, dtype=float) + 1e-300 * np.eye(mean.size)) \
            if np.any(cov) else np.zeros((mean.size, mean.size))
        draws = mean + rng.standard_normal((self.n, mean.size)) @ root.T
        self.particles = np.asarray(self.model.apply_limits(draws), dtype=float)
        self.weights = np.full(self.n, 1.0 / self.n)
        self._uniform = True

    @property
    def state_mean(self) -> np.ndarray:
        return self.weights @ self.particles

    @property
    def mean(self) -> float:
        return float(self.weights @ np.asarray(self.model.health(self.particles), dtype=float))

    @property
    def var(self) -> float:
        h = np.asarray(self.model.health(self.particles), dtype=float)
        d = h - self.weights @ h
        return float(self.weights @ (d * d))

    def predict_tick(self, drive: float) -> None:
        u = np.asarray(self.model.tick_inputs(np.asarray(float(drive)), self.dt), dtype=float)
        self.particles = equations.noisy_step(self.model, self.particles,
                                              np.broadcast_to(u, (self.n, u.size)), self.dt,
                                              self.rng)

    def update(self, measurement: Any) -> None:
        z = np.atleast_1d(np.asarray(measurement, dtype=float))
        r = np.asarray(self.model.output(self.particles), dtype=float) - z
        reweight(self, 0.5 * (r * r / self.R).sum(axis=1))

    def equal_weight_particles(self) -> np.ndarray:
        return equal_weight_particles(self)

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        drives = np.atleast_2d(np.asarray(drives, dtype=float))
        n_ticks = np.asarray(n_ticks, dtype=np.int64)
        start = self.equal_weight_particles()
        horizon = max(int(n_ticks.max(initial=0)), 1)
        noise = self.rng.standard_normal((horizon, self.n, start.shape[1])) @ self.chol.T
        h_end, first = state_particle_predict(self.model, start, drives, n_ticks, noise,
                                              self.dt)
        return particle_statistics(h_end, first, self.risk, float(self.model.critical))


def state_particle_predict(model: Any, particles: np.ndarray, drives: np.ndarray,
                           n_ticks: np.ndarray, noise: np.ndarray, dt: float
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Every particle (N, n_x) along every plan, ``noise`` (T, N, n_x) the additive process
    noise of each tick and particle, common to all plans: the end-of-plan health indicators
    (n, N) and the first tick (1-based) at which each reaches the model's critical value
    (-1: never)."""
    n, horizon = drives.shape
    critical = float(model.critical)
    order = np.argsort(-n_ticks, kind="stable")  # the plans still running form a prefix
    counts = n_ticks[order]
    d = drives[order]
    x = np.repeat(np.asarray(particles, dtype=float)[None, :, :], n, axis=0)
    first = np.full(x.shape[:2], -1, dtype=np.int64)
    for t in range(min(horizon, int(counts.max(initial=0)))):
        m = int(np.searchsorted(-counts, -t, side="left"))  # plans with n_ticks > t
        u = np.asarray(model.tick_inputs(d[:m, t], dt), dtype=float)[:, None, :]
        x[:m] = model.apply_limits(model.next_state(x[:m], u, dt) + noise[t][None])
        hit = (first[:m] < 0) & (np.asarray(model.health(x[:m]), dtype=float) >= critical)
        first[:m][hit] = t + 1
    h = np.asarray(model.health(x), dtype=float)
    out_h = np.empty_like(h)
    out_first = np.empty_like(first)
    out_h[order] = h
    out_first[order] = first
    return out_h, out_first
