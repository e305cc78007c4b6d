"""Poses along a path in one compiled pass each: cell centres in the map frame, then
yaw, rounding to the wire's grid and length. Vectorised numpy costs a temporary per
step; on a 250k-cell path that is most of what the engine adds to the search."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wayplan.kernels.config import JIT


@njit(**JIT)
def cell_centres(
    cells: np.ndarray,  # (n, 2) int64 [x, y]
    origin_x: float,
    origin_y: float,
    origin_yaw: float,
    resolution: float,
    out: np.ndarray,  # (n, 3) float64; columns 0 and 1 are written
) -> None:
    c, s = math.cos(origin_yaw), math.sin(origin_yaw)
    for i in range(cells.shape[0]):
        lx = (cells[i, 0] + 0.5) * resolution
        ly = (cells[i, 1] + 0.5) * resolution
        out[i, 0] = origin_x + c * lx - s * ly
        out[i, 1] = origin_y + s * lx + c * ly


@njit(**JIT)
def finish_poses(
    poses: np.ndarray,  # (n, 3) float64, x and y filled in
    goal_yaw: float,
    has_goal_yaw: bool,
    decimals: int,
) -> float:
    """Round x, y to ``decimals``; yaw of each pose towards the next (the last keeps
    the one before unless ``has_goal_yaw``), rounded too; returns the polyline length
    of the rounded points."""
    n = poses.shape[0]
    scale = 10.0**decimals
    # Steps are taken between the rounded points in whole grid units, which are exact:
    # equal steps compare equal, and a cell path has a handful of distinct ones, so a
    # step equal to the last reuses its length and yaw instead of sqrt and atan2.
    length = 0.0
    last_dx = last_dy = math.nan
    step = yaw = 0.0
    px = py = 0.0
    for i in range(n):
        x = np.rint(poses[i, 0] * scale)
        y = np.rint(poses[i, 1] * scale)
        poses[i, 0] = x / scale
        poses[i, 1] = y / scale
        if i:
            dx = x - px
            dy = y - py
            if dx != last_dx or dy != last_dy:
                step = math.sqrt(dx * dx + dy * dy)
                yaw = np.rint(math.atan2(dy, dx) * scale) / scale
                last_dx, last_dy = dx, dy
            length += step
            poses[i - 1, 2] = yaw
        px, py = x, y
    length /= scale
    if n:
        if has_goal_yaw:
            poses[n - 1, 2] = np.rint(goal_yaw * scale) / scale
        elif n > 1:
            poses[n - 1, 2] = poses[n - 2, 2]
        else:
            poses[n - 1, 2] = 0.0
    return length
