"""The world the vehicle drives in: the terrain grid, exact geometry, sensing and belief.

- :mod:`.grid`: the true terrain map (a seeded random map that connects start and goal, a CSV
  or, through :mod:`.raster`, a GeoTIFF file) and the corner-graph connectivity;
- :mod:`.geometry`: exact traversal of straight segments through the cells and the time,
  terrain and load of a polyline (docs/reference.md §2.2);
- :mod:`.sensing`: the sensor window and the belief map, observed cells plus the estimator's
  values elsewhere (§2.3);
- :mod:`.estimators`: the built-in terrain estimators for unobserved cells (plugins).
"""
