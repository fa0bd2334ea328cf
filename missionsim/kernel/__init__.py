"""The mission kernel: one mission as SimPy processes, and what it records.

- :mod:`missionsim.kernel.mission`: :func:`~missionsim.kernel.mission.run_mission` builds the
  scenario's components by name, wires the processes, runs them and gives a
  :class:`~missionsim.kernel.mission.MissionResult` (the summary, the steps and plans tables);
  observers see it through a :class:`~missionsim.kernel.mission.MissionContext` (a
  :class:`~missionsim.contracts.MissionView`).
- :mod:`missionsim.kernel.processes`: the processes: the vehicle driving legs, the sensor's
  sweeps, the health monitor's ticks (truth, measurement, estimate) and the navigator's
  replans.  They wire components together and compute no costs.
- :mod:`missionsim.kernel.records`: the named records they keep (legs, step rows, plan rows)
  and what observers get (``Tick``, ``Replan``, defined in :mod:`missionsim.contracts`); the
  output columns are their fields.
"""
