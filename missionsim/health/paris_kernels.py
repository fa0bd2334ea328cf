"""The compiled equations of the Paris law (:mod:`missionsim.health.paris`), which the
filters' compiled loops (:mod:`missionsim.health.filter_kernels`) call.

- :func:`mean_step_equation`: f + K max(f, 0)^p2 for an array of particles, in place;
- :func:`linearize_equation`: the rectified-Gaussian EKF prediction of one tick and its
  Jacobian (:meth:`ParisLaw.linearize <missionsim.health.paris.ParisLaw.linearize>`);
- :data:`EQUATIONS`: both, with their bindings to the loops (the EKF prediction of every plan,
  serial or over threads, and every particle along every plan).

The plain references (:func:`missionsim.health.ekf.ekf_predict_reference`,
:func:`missionsim.health.particle.particle_predict_reference` on the model's ``linearize`` and
``mean_step``) give the same numbers; tests compare them.
"""

from __future__ import annotations

import math
import sys

import numba

from missionsim import numba_cache
from missionsim.health import filter_kernels as loops
from missionsim.health.filter_kernels import LINEARIZE, STEP
from missionsim.health.paris import F_FLOOR, SD_FLOOR, SQRT_2PI

numba_cache.install()  # before the first cached kernel: its cache follows its imports

__all__ = ["EQUATIONS", "F_FLOOR", "SD_FLOOR", "SQRT_2PI", "linearize_equation",
           "linearize_inline", "mean_step_equation"]

INV_SQRT_2PI = 1.0 / SQRT_2PI
INV_SQRT2 = 1.0 / math.sqrt(2.0)


@numba.njit(cache=True, inline="always")
def _rectified(m, v, K, p2, root):  # pragma: no cover - compiled
    """One tick of the rectified-Gaussian EKF prediction: (next mean, Jacobian)."""
    v2 = max(v, SD_FLOOR * SD_FLOOR)
    if m > 0.0 and m * m > 81.0 * v2:  # z > 9: Phi = 1, phi = 0 to double precision
        cdf = 1.0
        fbar = m
    else:
        sd = math.sqrt(v2)
        z = m / sd
        cdf = 0.5 * math.erfc(z * -INV_SQRT2)
        fbar = m * cdf + sd * math.exp(-0.5 * z * z) * INV_SQRT_2PI
    if fbar > F_FLOOR:
        if root:  # pw / fbar = 1 / sqrt(fbar): one division fewer
            pw = math.sqrt(fbar)
            return m + K * pw, 1.0 + K * p2 * cdf / pw
        pw = fbar ** p2
        return m + K * pw, 1.0 + K * p2 * (pw / fbar) * cdf
    return m, 1.0


# ---- the law's compiled equations, for the filters' loops (missionsim.health.filter_kernels) --

@numba.njit(STEP, cache=True, error_model="numpy")
def mean_step_equation(f, K, params):  # pragma: no cover - compiled
    """f <- f + K max(f, 0)^p2 for every particle (params = [p2]); a square root for
    p2 = 0.5 (the paper's), which vectorises."""
    p2 = params[0]
    if p2 == 0.5:
        for i in range(f.size):
            x = f[i]
            f[i] = x + K * math.sqrt(max(x, 0.0))
    else:
        for i in range(f.size):
            x = f[i]
            g = x ** p2 if x > 0.0 else 0.0
            f[i] = x + K * g


@numba.njit(cache=True, inline="always")
def linearize_inline(m, v, K, params):  # pragma: no cover - compiled
    """:func:`linearize_equation`'s body, for a kernel that names it as a global: numba then
    inlines it (a function passed in as an argument is called, not inlined)."""
    p2 = params[0]
    return _rectified(m, v, K, p2, p2 == 0.5)


@numba.njit(LINEARIZE, cache=True)
def linearize_equation(m, v, K, params):  # pragma: no cover - compiled
    """:meth:`ParisLaw.linearize <missionsim.health.paris.ParisLaw.linearize>` of one state
    (params = [p2])."""
    return linearize_inline(m, v, K, params)


#: this module, through which the bindings name the equations: numba caches a function that
#: passes another as ``module.function``, not one that passes a bare global
_here = sys.modules[__name__]


# ---- the bindings: the law's equations passed to the filters' loops (cached, no Python cost) --

@numba.njit(cache=True)
def _ekf_predict(params, mean0, var0, drives, n_ticks, q, critical, z_alpha,
                 floor):  # pragma: no cover - compiled
    return loops.ekf_predict_of(_here.linearize_equation, params, mean0, var0, drives, n_ticks,
                                q, critical, z_alpha, floor)


@numba.njit(cache=True)
def _ekf_predict_threads(params, mean0, var0, drives, n_ticks, q, critical, z_alpha, floor,
                         threads):  # pragma: no cover - compiled
    return loops.ekf_predict_threads(_here.linearize_equation, params, mean0, var0, drives, n_ticks,
                                     q, critical, z_alpha, floor, threads)


@numba.njit(cache=True)
def _particle_predict(params, particles, drives, n_ticks, noise, critical,
                      floor):  # pragma: no cover - compiled
    return loops.particle_predict_of(_here.mean_step_equation, params, particles, drives,
                                     n_ticks, noise, critical, floor)


#: the law's compiled equations and their bindings (ParisLaw.compiled_equations)
EQUATIONS = loops.Equations(mean_step=mean_step_equation, linearize=linearize_equation,
                            bindings=loops.Bindings(ekf_predict=_ekf_predict,
                                                    ekf_predict_threads=_ekf_predict_threads,
                                                    particle_predict=_particle_predict))
