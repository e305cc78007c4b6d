"""Exact grid traversal (Amanatides & Woo 1987): the cells a ray or a segment passes
through, in order, and the first blocked one.

Coordinates are continuous cell units: cell ``(i, j)`` spans ``[i, i+1) x [j, j+1)``
and ``blocked[j, i]`` is non-zero where a beam or a body may not go. A segment that
passes exactly through a cell corner visits the x-side cell first, so a diagonal
squeeze between two blocked cells counts as a hit.
"""

import math

from numba import njit

from wayplan.kernels.config import JIT_NO_NRT


@njit(inline="always", **JIT_NO_NRT)
def _axis_start(t, p, d, i):
    """Ray parameter of the first cell boundary crossed on one axis, and its spacing."""
    if d > 0.0:
        return t + (i + 1 - p) / d, 1.0 / d
    if d < 0.0:
        return t + (i - p) / d, -1.0 / d
    return math.inf, math.inf


@njit(**JIT_NO_NRT)
def ray_hit(blocked, x0, y0, dx, dy, t_max, outside_blocks):
    """Smallest ``t`` in ``[0, t_max]`` at which ``(x0, y0) + t * (dx, dy)`` is in a
    blocked cell, or ``inf`` when there is none.

    Cells outside the map count as blocked when ``outside_blocks``; otherwise the map
    ends in empty space (a beam that leaves the map returns nothing)."""
    h, w = blocked.shape
    t = 0.0
    px, py = x0, y0
    ix = math.floor(px)
    iy = math.floor(py)
    if not (0 <= ix < w and 0 <= iy < h):
        if outside_blocks:
            return 0.0
        # Enter the map rectangle first (slab test), then traverse from there.
        t_lo, t_hi = 0.0, t_max
        for axis in range(2):
            p = x0 if axis == 0 else y0
            d = dx if axis == 0 else dy
            size = w if axis == 0 else h
            if d == 0.0:
                if p < 0.0 or p >= size:
                    return math.inf
            else:
                a = (0.0 - p) / d
                b = (size - p) / d
                if a > b:
                    a, b = b, a
                t_lo = max(t_lo, a)
                t_hi = min(t_hi, b)
        if t_lo >= t_hi:
            return math.inf
        t = t_lo
        px = x0 + t * dx
        py = y0 + t * dy
        ix = min(max(math.floor(px), 0), w - 1)
        iy = min(max(math.floor(py), 0), h - 1)
    if blocked[iy, ix]:
        return t
    step_x = 1 if dx > 0.0 else -1
    step_y = 1 if dy > 0.0 else -1
    next_x, delta_x = _axis_start(t, px, dx, ix)
    next_y, delta_y = _axis_start(t, py, dy, iy)
    while True:
        if next_x <= next_y:
            t = next_x
            ix += step_x
            next_x += delta_x
        else:
            t = next_y
            iy += step_y
            next_y += delta_y
        if t > t_max:
            return math.inf
        if not (0 <= ix < w and 0 <= iy < h):
            return t if outside_blocks else math.inf
        if blocked[iy, ix]:
            return t


@njit(**JIT_NO_NRT)
def segment_clear(blocked, x0, y0, x1, y1):
    """True when the closed segment enters no blocked cell and stays inside the map."""
    return ray_hit(blocked, x0, y0, x1 - x0, y1 - y0, 1.0, True) == math.inf
