"""The filters' compiled loops, one per filter, for any scalar model that declares compiled
equations (:class:`~missionsim.health.protocols.CompiledEquations`).

A model's compiled equations are numba functions of one scalar state with the signatures
below, taking the model's parameters as a float64 array; the loops here receive them as
first-class functions (numba ``FunctionType``), so one compiled loop serves every model, and
the loops are compiled with explicit signatures, so that numba's cache keeps them between
processes:

- ``mean_step(f, K, params)``: the noise-free transition of one tick of an array of
  particles, in place (:data:`STEP`);
- ``linearize(m, v, K, params) -> (m', jac)``: the EKF's prediction of one tick from
  N(m, v) and its Jacobian (:data:`LINEARIZE`).

- :func:`ekf_predict` / :func:`ekf_predict_threads`: the EKF prediction of every plan, held at
  the floor (the numbers of :func:`missionsim.health.ekf.ekf_predict_reference`);
- :func:`ekf_tick`: one tick of the estimator's prediction;
- :func:`particle_predict`: every particle along every plan with common process noise (the
  numbers of :func:`missionsim.health.particle.particle_predict_reference`).

The four loops are compiled, or loaded from numba's cache, when first used (a module
``__getattr__``), not at import: a signature given to ``numba.njit`` compiles at decoration,
and a run with a model that has bindings builds none of them while the bindings load from the
cache (compiling the threaded binding builds ``ekf_predict_threads``, which it calls).  A binding compiles the body of a loop (:func:`ekf_predict_of`,
:func:`particle_predict_of`, inlined) around the model's own function, so a cold cache
compiles one function where it compiled two, and the loop over a function type was the
dearer of the two (3.2 s of 3.9 s of CPU for the Paris law's EKF prediction, on a slow
machine).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np
from numba import types

from missionsim import numba_cache
from missionsim.health.base import censor1

numba_cache.install()  # before the first cached kernel: its cache follows its imports
# its loops are compiled for the models' equations: their cache follows the models' modules too
numba_cache.takes_functions(__file__)

#: ``mean_step(f, K, params)``: the noise-free transition of one tick of every particle of
#: ``f`` (in place) under the drive K
STEP = types.void(types.float64[::1], types.float64, types.float64[::1])
#: ``linearize(m, v, K, params) -> (m', jac)`` of a compiled scalar model
LINEARIZE = types.UniTuple(types.float64, 2)(types.float64, types.float64, types.float64,
                                             types.float64[::1])



class Bindings(NamedTuple):
    """A model's cached numba functions that pass its compiled equations to the loops below
    (each is one line: ``return filter_kernels.ekf_predict_of(linearize, params, ...)``, with
    the loop's arguments after ``params``: the loop's body compiled around the model's own
    function; ``ekf_predict_threads`` calls the loop itself); None where the model has no such
    equation."""

    ekf_predict: Any = None
    ekf_predict_threads: Any = None
    particle_predict: Any = None


class Equations(NamedTuple):
    """A scalar model's compiled equations (:data:`STEP`, :data:`LINEARIZE`; None where it has
    none) and their :class:`Bindings`."""

    mean_step: Any = None
    linearize: Any = None
    bindings: Bindings = Bindings()


def run_ekf_predict(equations: Equations, params: np.ndarray, threads: int, *args: Any
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`ekf_predict` (``threads`` > 1: :func:`ekf_predict_threads`) of a model's
    ``linearize``, through its binding when it has one; ``args`` from ``mean0`` to ``floor``."""
    b = equations.bindings
    if threads > 1:
        if b.ekf_predict_threads is not None:
            return b.ekf_predict_threads(params, *args, threads)
        return _loop("ekf_predict_threads")(equations.linearize, params, *args, threads)
    if b.ekf_predict is not None:
        return b.ekf_predict(params, *args)
    return _loop("ekf_predict")(equations.linearize, params, *args)


def run_particle_predict(equations: Equations, params: np.ndarray, *args: Any
                         ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`particle_predict` of a model's ``mean_step``, through its binding when it has
    one; ``args`` from ``particles`` to ``floor``."""
    if equations.bindings.particle_predict is not None:
        return equations.bindings.particle_predict(params, *args)
    return _loop("particle_predict")(equations.mean_step, params, *args)


_step_fn = types.FunctionType(STEP)
_linearize_fn = types.FunctionType(LINEARIZE)
_f8, _i8 = types.float64, types.int64
_vec, _mat = types.float64[::1], types.float64[:, ::1]
_ivec, _imat = types.int64[::1], types.int64[:, ::1]


@numba.njit(inline="always")
def particle_predict_of(step, params, particles, drives, n_ticks, noise, critical,
                        floor):  # pragma: no cover - compiled
    """f <- max(floor, mean_step(f, K) + w) for every plan and particle, ``noise[t]`` shared
    by all plans; the end-of-plan faults (n, N) and the first tick at which each particle
    reaches ``critical`` (-1: never).  ``step`` moves one plan's particles at once (its loop
    over the particles vectorises).  Inlined where it is called: into :func:`particle_predict`
    (``step`` a first-class function) and into a model's binding (``step`` its own numba
    function, called directly: one compilation, no loop over a function type to compile)."""
    n = drives.shape[0]
    m = particles.size
    f_end = np.empty((n, m))
    first = np.full((n, m), -1, dtype=np.int64)
    for k in range(n):
        f = f_end[k]
        hit = first[k]
        f[:] = particles
        for t in range(min(n_ticks[k], drives.shape[1])):
            step(f, drives[k, t], params)
            w = noise[t]
            tick = t + 1
            for i in range(m):
                x = max(f[i] + w[i], floor)
                f[i] = x
                hit[i] = tick if (x >= critical and hit[i] < 0) else hit[i]
    return f_end, first


def _ekf_tick(linearize, params, mean, var, drive):  # pragma: no cover - compiled
    """``linearize`` of one tick of the estimator (no arrays)."""
    return linearize(mean, var, drive, params)


@numba.njit(cache=True, inline="always")
def _ekf_start(mean0, var0, drives, n_ticks):  # pragma: no cover - compiled
    """Every plan's state at the current tick, and the longest horizon any plan runs."""
    n, horizon = drives.shape
    mean = np.full(n, mean0)
    var = np.full(n, var0)
    rul = np.full(n, -1, dtype=np.int64)
    last = 0
    for k in range(n):
        last = max(last, min(n_ticks[k], horizon))
    return mean, var, rul, last


@numba.njit(inline="always")
def _ekf_chunk(linearize, params, mean, var, rul, drives, n_ticks, lo, hi, last, q, critical,
               z_alpha, floor):  # pragma: no cover - compiled
    bounded = floor > -np.inf
    za2 = z_alpha * z_alpha
    for t in range(last):
        for k in range(lo, hi):
            if t >= n_ticks[k]:
                continue
            m, jac = linearize(mean[k], var[k], drives[k, t], params)
            v = jac * jac * var[k] + q
            if bounded:  # loop-invariant: the unbounded model skips the hold entirely
                m, v = censor1(m, v, floor)
            mean[k] = m
            var[k] = v
            if rul[k] < 0:  # m + z_alpha sqrt(v) >= critical, without the square root
                gap = critical - m
                if z_alpha >= 0.0:
                    hit = gap <= 0.0 or gap * gap <= za2 * v
                else:
                    hit = gap <= 0.0 and gap * gap >= za2 * v
                if hit:
                    rul[k] = t + 1


@numba.njit(inline="always")
def ekf_predict_of(linearize, params, mean0, var0, drives, n_ticks, q, critical, z_alpha,
                   floor):  # pragma: no cover - compiled
    """The EKF prediction of every plan, held at the floor (:func:`censor1`), tick by tick for
    all plans at once: end-of-plan means and variances, and the first tick at which
    mean + z_alpha sd reaches ``critical`` (-1: never).  Inlined where it is called, as
    :func:`particle_predict_of` is."""
    mean, var, rul, last = _ekf_start(mean0, var0, drives, n_ticks)
    _ekf_chunk(linearize, params, mean, var, rul, drives, n_ticks, 0, mean.size, last, q,
               critical, z_alpha, floor)
    return mean, var, rul


def _particle_predict(step, params, particles, drives, n_ticks, noise, critical,
                      floor):  # pragma: no cover - compiled
    return particle_predict_of(step, params, particles, drives, n_ticks, noise, critical, floor)


def _ekf_predict(linearize, params, mean0, var0, drives, n_ticks, q, critical, z_alpha,
                 floor):  # pragma: no cover - compiled
    return ekf_predict_of(linearize, params, mean0, var0, drives, n_ticks, q, critical, z_alpha,
                          floor)


def _ekf_predict_threads(linearize, params, mean0, var0, drives, n_ticks, q, critical, z_alpha,
                        floor, threads):  # pragma: no cover - compiled
    """:func:`ekf_predict` with the plans split over ``threads`` threads (same numbers)."""
    mean, var, rul, last = _ekf_start(mean0, var0, drives, n_ticks)
    n = mean.size
    for ch in numba.prange(threads):
        _ekf_chunk(linearize, params, mean, var, rul, drives, n_ticks, ch * n // threads,
                   (ch + 1) * n // threads, last, q, critical, z_alpha, floor)
    return mean, var, rul


_EKF_OUT = types.Tuple((_vec, _vec, _ivec))
#: the loops: name -> (plain function, explicit signature, numba options)
_LOOPS: dict[str, tuple[Any, Any, dict[str, Any]]] = {
    "particle_predict": (_particle_predict,
                         types.Tuple((_mat, _imat))(_step_fn, _vec, _vec, _mat, _ivec, _mat, _f8,
                                                    _f8),
                         {"error_model": "numpy"}),
    "ekf_tick": (_ekf_tick, types.UniTuple(_f8, 2)(_linearize_fn, _vec, _f8, _f8, _f8), {}),
    "ekf_predict": (_ekf_predict,
                    _EKF_OUT(_linearize_fn, _vec, _f8, _f8, _mat, _ivec, _f8, _f8, _f8, _f8), {}),
    "ekf_predict_threads": (_ekf_predict_threads,
                            _EKF_OUT(_linearize_fn, _vec, _f8, _f8, _mat, _ivec, _f8, _f8, _f8,
                                     _f8, _i8),
                            {"parallel": True}),
}


def _loop(name: str) -> Any:
    """The loop ``name``'s numba dispatcher, compiled (or loaded from numba's cache) on first
    use with its explicit signature, then kept as this module's attribute of that name."""
    fn, signature, options = _LOOPS[name]
    dispatcher = numba.njit(signature, cache=True, **options)(fn)
    globals()[name] = dispatcher
    return dispatcher


def __getattr__(name: str) -> Any:
    """``filter_kernels.ekf_predict`` and the other loops (PEP 562), built on first access: by
    Python callers, and by numba when it compiles a binding that names one."""
    if name in _LOOPS:
        return _loop(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
