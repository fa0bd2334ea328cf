"""Cost-to-go fields from the goal over the belief map, one per speed (docs/reference.md §2.4
step 3, §2.6), as strategy objects behind one interface (:class:`~missionsim.planning.fields.
base.CostToGo`: ``distances()``, then ``profiles()``).

Two settings pick the strategy (:data:`missionsim.planning.step.STRATEGIES`): the *graph*,
``planner.cost_to_go`` ("corner": the 8-connected corner graph; "field_dstar": Field D*'s
interpolated field and any-angle paths), and the *algorithm*, the planner's ``field=`` keyword
(from scratch, incremental, or the plain reference; never a different decision).

=======================  ================================================================
module                   holds
=======================  ================================================================
``base``                 the interface, and the :class:`~.base.FieldSpec` a strategy plans over
``heap``                 the priority queues every search shares
``corner_graph``         the corner graph's edges, quantised weights and canonical next hops
``corner_dijkstra``      Dijkstra from scratch (:class:`~.corner_dijkstra.CornerDijkstra`)
``dstar_lite``           D* Lite repair (:class:`~.dstar_lite.CornerDStarLite`)
``interpolation``        Field D*'s closed forms across a cell
``field_dstar``          Field D* from scratch (:class:`~.field_dstar.FieldDStar`)
``field_dstar_repair``   the LPA* repair of Field D* (:class:`~.field_dstar_repair.FieldDStarRepair`)
``field_dstar_paths``    any-angle path extraction over a Field D* field
``reference``            the plain oracles: scipy's Dijkstra on the explicit corner graph
                         (:class:`~.reference.CornerReference`) and pure-Python Field D*
                         (:class:`~.reference.FieldDStarReference`)
=======================  ================================================================
"""
