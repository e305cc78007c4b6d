"""Grid scenes the closed-loop tests drive on: a walled 10 x 6 m room with one convex
obstacle on the line from the start (1, 3) to the goal (9, 3)."""

from __future__ import annotations

import numpy as np

from wayplan.grid import LETHAL, Grid, Origin

RESOLUTION = 0.05
WIDTH_M, HEIGHT_M = 10.0, 6.0
START = (1.0, 3.0, 0.0)
GOAL = (9.0, 3.0)
SCENES = [("disc", 0.0), ("box", 0.15)]


def room(obstacle: str, offset: float) -> Grid:
    """The room with its obstacle centred at (5, 3 + offset): a disc of radius 0.8 m or
    a 1 x 2 m box."""
    rows, cols = round(HEIGHT_M / RESOLUTION), round(WIDTH_M / RESOLUTION)
    ys, xs = np.mgrid[0:rows, 0:cols]
    cx, cy = (xs + 0.5) * RESOLUTION - 5.0, (ys + 0.5) * RESOLUTION - 3.0 - offset
    if obstacle == "disc":
        inside = cx**2 + cy**2 <= 0.8**2
    else:
        inside = (np.abs(cx) <= 0.5) & (np.abs(cy) <= 1.0)
    cost = np.where(inside, LETHAL, 0).astype(np.uint8)
    cost[0, :] = cost[-1, :] = cost[:, 0] = cost[:, -1] = LETHAL
    return Grid(cost, RESOLUTION, Origin())


def costmap_spec(grid: Grid) -> dict:
    """``grid`` as a wire ``costmap`` map spec (JSON-ready)."""
    return {
        "kind": "costmap",
        "width": grid.width,
        "height": grid.height,
        "resolution": grid.resolution,
        "data": grid.cost.astype(int).ravel().tolist(),
    }
