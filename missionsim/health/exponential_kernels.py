"""The compiled equation of the exponential degradation model
(:mod:`missionsim.health.exponential`), which the particle filter's compiled loop
(:func:`missionsim.health.filter_kernels.particle_predict`) calls: the numbers of
:func:`missionsim.health.particle.particle_predict_reference` run on the model's ``mean_step``
(tests compare them).
"""

from __future__ import annotations

import math
import sys

import numba

from missionsim import numba_cache
from missionsim.health import filter_kernels as loops
from missionsim.health.filter_kernels import STEP

numba_cache.install()  # before the first cached kernel: its cache follows its imports


@numba.njit(STEP, cache=True, error_model="numpy")
def mean_step_equation(f, K, params):  # pragma: no cover - compiled
    """f <- f + (exp(K) - 1) max(f + c, 0) for every particle (params = [c])."""
    c = params[0]
    g = math.expm1(K)
    for i in range(f.size):
        x = f[i]
        f[i] = x + g * max(x + c, 0.0)


#: this module, through which the bindings name the equations: numba caches a function that
#: passes another as ``module.function``, not one that passes a bare global
_here = sys.modules[__name__]


@numba.njit(cache=True)
def _particle_predict(params, particles, drives, n_ticks, noise, critical,
                      floor):  # pragma: no cover - compiled
    return loops.particle_predict_of(_here.mean_step_equation, params, particles, drives,
                                     n_ticks, noise, critical, floor)


#: the model's compiled equation and its binding (ExponentialDegradation.compiled_equations)
EQUATIONS = loops.Equations(mean_step=mean_step_equation,
                            bindings=loops.Bindings(particle_predict=_particle_predict))
