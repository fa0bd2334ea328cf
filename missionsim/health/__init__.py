"""The health of the vehicle: fault models, and prognosers that estimate and predict the fault.

- :mod:`missionsim.health.base`: the protocols a fault model and a prognoser follow
  (``FaultModel``, ``Prognoser``), the ``Prediction`` of a batch of plans, and what they share
  (the floor a fault is held at, the moments of a Gaussian held at it).
- :mod:`missionsim.health.protocols`: the optional members, declared: compiled kernels (and
  when a filter runs them), ``check_config``, a prognoser's ``seed``, a cost function's
  ``prognosis_term``.
- Fault models: :mod:`~missionsim.health.paris` (the Paris law, the paper's),
  :mod:`~missionsim.health.exponential` and :mod:`~missionsim.health.battery`; the compiled
  kernels of the first two are in :mod:`~missionsim.health.paris_kernels` and
  :mod:`~missionsim.health.exponential_kernels`.
- Prognosers: :mod:`~missionsim.health.ekf` (the extended Kalman filter, the paper's) and
  :mod:`~missionsim.health.particle` (a bootstrap particle filter); each has a plain numpy
  prediction for any fault model, which a model's compiled kernel replaces when it applies.
  :mod:`~missionsim.health.adaptive` (an EKF over the fault and log p1 that learns the Paris
  law's coefficient) has its own numpy prediction of the joint Gaussian.
"""
