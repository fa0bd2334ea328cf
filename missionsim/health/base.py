"""Interfaces of the health components: fault models and prognosers.

A *fault model* turns the load history of a health tick into a scalar damage *drive* K, moves the
fault one tick under that drive, and gives the linearisation an EKF needs.  It also brings the
additive *damage proxy* that the cost-to-go field sums along graph edges (docs/reference.md
§2.6), and declares
its physical *floor* (0 for a crack length or a capacity fade): the truth, the particles and the
estimates are held at or above it (``fault.bounded = false`` lowers it to -inf, the literal
unbounded equation, for reproduction only).

A *prognoser* estimates the fault online (one measurement per tick) and predicts, for a batch of
candidate plans at once, the fault at the end of each plan: its mean, variance, FVaR_alpha, and the
tick at which the alpha-quantile first reaches the critical fault (the RUL).

The two protocols and the :class:`Prediction` are defined in :mod:`missionsim.contracts` (what
plugins receive, imported by nothing of the kernel) and named here too; this module holds the
shared code of the built-in models.
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import Any

import numba
import numpy as np

from missionsim import numba_cache

# the component protocols and the prediction are part of the contract (missionsim.contracts)
from missionsim.contracts import FaultModel, Prediction, Prognoser
from missionsim.health.equations import OneStateEquations

numba_cache.install()  # before the first cached kernel: its cache follows its imports

__all__ = ["FaultModel", "FaultModelBase", "Prediction", "Prognoser", "censor1", "censored_moments",
           "gaussian_extras", "hold", "model_floor", "ndtr", "normal_cdf", "normal_quantile",
           "power_load_drive"]


def ndtr(x: Any) -> Any:
    """Phi(x), the standard normal CDF, elementwise: :func:`scipy.special.ndtr`, imported on
    first use (the plain paths that take it on arrays; a run on the compiled paths never
    imports scipy.special, a second of import on a slow machine)."""
    from scipy.special import ndtr as phi

    return phi(x)


_STANDARD_NORMAL = NormalDist()


def normal_cdf(x: float) -> float:
    """Phi(x) of one number, 0.5 erfc(-x / sqrt 2): the compiled paths' formula
    (:func:`censor1`); within 1e-16 absolute of :func:`scipy.special.ndtr` (tests compare)."""
    return 0.5 * math.erfc(-float(x) * INV_SQRT2)


def normal_quantile(p: float) -> float:
    """Phi^-1(p) of one probability (-inf at 0, inf at 1, NaN outside [0, 1]): the standard
    library's (Wichura's AS 241), within 2e-15 relative of :func:`scipy.special.ndtri` (tests
    compare), without importing scipy.special."""
    p = float(p)
    if not 0.0 < p < 1.0:
        return -math.inf if p == 0.0 else math.inf if p == 1.0 else math.nan
    return _STANDARD_NORMAL.inv_cdf(p)


# A fault model may also have ``params`` (dict[str, missionsim.params.Param], its own keys in
# [fault]), a ``check_config`` and compiled kernels: the protocols of missionsim.health.protocols.
# ``own_keys`` (a tuple of names) says which built-in [fault] keys are its own parameters (the
# Paris law's p1, p2, p3); with its ``params`` they are the keys a scenario's [truth] may set.


class FaultModelBase(OneStateEquations):
    """The settings of the ``[fault]`` section every fault model shares; models may extend it.

    Subclasses call ``super().__init__(config)`` and add their own parameters.  A model whose
    fault has another physical floor than 0 sets the class attribute ``physical_floor``.  A
    scalar model is the one-state case of a health model given as its equations
    (:class:`~missionsim.health.equations.OneStateEquations`: state, input and output
    ``fault``/``drive``/``fault``, derived from its ``mean_step``).
    """

    physical_floor = 0.0

    def __init__(self, config: Any) -> None:
        self.process_var = float(config.process_var)
        self.critical = float(config.critical)
        self.initial_mean = float(config.initial_mean)
        self.initial_var = float(config.initial_var)
        self.floor = model_floor(self.physical_floor, config)


def model_floor(physical_floor: float, config: Any) -> float:
    """The floor a fault model holds its fault at: ``physical_floor``, or -inf when the scenario
    asks for the literal unbounded equation (``fault.bounded = false``)."""
    return float(physical_floor) if getattr(config, "bounded", True) else -math.inf


def hold(fault: Any, floor: float) -> Any:
    """max(floor, fault), elementwise (a float stays a float)."""
    if isinstance(fault, float):
        return fault if fault >= floor else float(floor)
    return np.maximum(fault, floor)


def censored_moments(mean: Any, var: Any, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance of max(floor, Y) for Y ~ N(mean, var), elementwise.

    The moment-matched Gaussian of a fault held at its floor: the estimators' and the Gaussian
    prognosers' way of respecting the floor (the mass of N(mean, var) below it is moved onto
    it, as the truth's transition does).  With d = mean - floor, s = sqrt(var), z = d / s:
    E = floor + d Phi(z) + s phi(z),  E[(X - floor)^2] = (d^2 + var) Phi(z) + d s phi(z).
    Identity where z > 9 (Phi = 1, phi = 0 to double precision) and for floor = -inf; the same
    numbers as the compiled :func:`censor1`.
    """
    mean = np.asarray(mean, dtype=float)
    var = np.maximum(np.asarray(var, dtype=float), 0.0)
    if floor == -math.inf:
        return mean, var
    d = mean - floor
    sd = np.sqrt(var)
    clear = (d > 0.0) & (d * d > 81.0 * var)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0.0, d / np.where(sd > 0.0, sd, 1.0), 0.0)
    cdf = ndtr(z)
    pdf = np.exp(-0.5 * z * z) * INV_SQRT_2PI
    m1 = d * cdf + sd * pdf
    m2 = (d * d + var) * cdf + d * sd * pdf
    point = sd <= 0.0  # no spread: max(floor, mean) exactly
    out_mean = np.where(clear, mean, np.where(point, np.maximum(mean, floor), floor + m1))
    out_var = np.where(clear, var, np.where(point, 0.0, np.maximum(m2 - m1 * m1, 0.0)))
    return out_mean, out_var


INV_SQRT2 = 1.0 / math.sqrt(2.0)
INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@numba.njit(cache=True, inline="always")
def censor1(m: float, v: float, floor: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:func:`censored_moments` of one state, compiled: (mean, var) of max(floor, N(m, v))."""
    v = max(v, 0.0)
    d = m - floor
    if (d > 0.0 and d * d > 81.0 * v) or floor == -np.inf:
        return m, v
    if v <= 0.0:
        return max(m, floor), 0.0
    sd = math.sqrt(v)
    z = d / sd
    cdf = 0.5 * math.erfc(-z * INV_SQRT2)
    pdf = math.exp(-0.5 * z * z) * INV_SQRT_2PI
    m1 = d * cdf + sd * pdf
    m2 = (d * d + v) * cdf + d * sd * pdf
    return floor + m1, max(m2 - m1 * m1, 0.0)


def power_load_drive(rate: float, load: Any, reference_load: float, exponent: float,
                     duration: Any) -> np.ndarray:
    """rate * (L / L_ref)^m * dt: a stress-weighted time, additive over pieces."""
    load = np.asarray(load, dtype=float)
    return rate * (load / reference_load) ** exponent * np.asarray(duration, dtype=float)


def gaussian_extras(mean: np.ndarray, var: np.ndarray, risk: float, critical: float) -> dict:
    """``cvar``, ``exceed`` and ``censored_fraction`` of Gaussian end-of-plan faults N(mean, var).

    CVaR_a = mu + sigma phi(z_a) / (1 - a); P(f >= critical) = 1 - Phi((critical - mu) / sigma).
    """
    z = normal_quantile(risk)
    tail = math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi) / (1.0 - risk)
    mean = np.asarray(mean, dtype=np.float64)
    var = np.asarray(var, dtype=np.float64)
    if mean.shape != var.shape or mean.ndim != 1:
        mean, var = np.broadcast_arrays(mean, var)
    shape = mean.shape
    cvar, below = _gaussian_tails(np.ascontiguousarray(mean).reshape(-1),
                                  np.ascontiguousarray(var).reshape(-1), tail, float(critical))
    cvar, below = cvar.reshape(shape), below.reshape(shape)
    return {"cvar": cvar, "exceed": 1.0 - below, "censored_fraction": below}


@numba.njit(cache=True)
def _gaussian_tails(mean, var, tail, critical):  # pragma: no cover - compiled
    """mu + sigma * tail and Phi((critical - mu) / sigma) (a step at sigma = 0), elementwise."""
    cvar = np.empty(mean.size)
    below = np.empty(mean.size)
    for k in range(mean.size):
        sd = math.sqrt(max(var[k], 0.0))
        cvar[k] = mean[k] + sd * tail
        if sd > 0.0:
            below[k] = 0.5 * math.erfc(-((critical - mean[k]) / sd) / math.sqrt(2.0))
        else:
            below[k] = 1.0 if mean[k] < critical else 0.0
    return cvar, below
