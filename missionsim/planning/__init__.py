"""The prognosis-enhanced receding-horizon planner (docs/reference.md §2.4), module by module in
the order data flows through one replan (:meth:`missionsim.planning.step.Planner.step`):

- :mod:`~missionsim.planning.step`: the :class:`~missionsim.planning.step.Planner`, its five
  steps, and the :class:`~missionsim.planning.step.Decision` of a replan;
- :mod:`~missionsim.planning.window`: step 1, the candidates s' and the pieces of the segments
  s -> s' (compiled); :mod:`~missionsim.planning.window_reference` the plain numpy version;
- :mod:`~missionsim.planning.rates`: the weight and drive per unit length of each cell, kept
  across replans;
- :mod:`~missionsim.planning.fields`: step 2, the cost-to-go field from the goal, one strategy
  object per algorithm behind one interface;
- :mod:`~missionsim.planning.profiles`: step 3, time, terrain and per-tick drives of every plan
  s -> s' -> goal along the field (tick binning included), which the prognoser then predicts;
- :mod:`~missionsim.planning.selection`: step 4, the feasible pairs compete on the cost J;
- :mod:`~missionsim.planning.execution`: step 5, where the vehicle stops driving towards s'.

Beside the step: :mod:`~missionsim.planning.costs` and :mod:`~missionsim.planning.risk` (the
cost functions: edge weights, feasibility, J) and :mod:`~missionsim.planning.progress` (how much
of a mission was accomplished).
"""
