"""Where the vehicle stops executing a plan: s'', the exit of the segment s -> s' from the
implementation area (docs/reference.md §2.4 step 7)."""

from __future__ import annotations

import math

#: Coordinates within this of an integer are snapped onto the grid line.
SNAP = 1e-9


def implementation_box(s: tuple[float, float]) -> tuple[float, float, float, float]:
    """Bounds of the cells whose closure contains s: 2x2 cells at a node, 2 on an edge."""
    x, y = s
    if x == math.floor(x):
        x0, x1 = x - 1.0, x + 1.0
    else:
        x0 = float(math.floor(x)); x1 = x0 + 1.0
    if y == math.floor(y):
        y0, y1 = y - 1.0, y + 1.0
    else:
        y0 = float(math.floor(y)); y1 = y0 + 1.0
    return x0, x1, y0, y1


def _snap(c: float) -> float:
    r = round(c)
    return float(r) if abs(c - r) < SNAP else c


def exit_point(s: tuple[float, float], target: tuple[float, float]) -> tuple[float, float]:
    """s'': where the segment s -> target leaves the implementation area (target if it does not)."""
    x0, x1, y0, y1 = implementation_box(s)
    dx, dy = target[0] - s[0], target[1] - s[1]
    t_exit, axis, bound = 1.0, -1, 0.0
    if dx != 0:
        b = x1 if dx > 0 else x0
        t = (b - s[0]) / dx
        if t < t_exit:
            t_exit, axis, bound = t, 0, b
    if dy != 0:
        b = y1 if dy > 0 else y0
        t = (b - s[1]) / dy
        if t < t_exit - 1e-15:
            t_exit, axis, bound = t, 1, b
        elif axis == 0 and abs(t - t_exit) <= 1e-15:
            axis = 2  # leaves through a corner node
    if axis < 0:
        return (float(target[0]), float(target[1]))
    px, py = s[0] + t_exit * dx, s[1] + t_exit * dy
    if axis == 0:
        return (bound, _snap(py))
    if axis == 1:
        return (_snap(px), bound)
    return (float(round(px)), float(round(py)))
