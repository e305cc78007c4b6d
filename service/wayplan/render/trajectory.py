"""A driven trajectory: the poses a robot took (map frame, metres) as a polyline, and
the robot's disc with a heading tick at the last pose.

The simulated robot (``wayplan_sim``) draws it over a map and a planned path, in a
picture and in each frame of an animation. No Pillow at import (see
``wayplan.render.layers``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wayplan.render import palette
from wayplan.render.layers import RGB, PathLayer

if TYPE_CHECKING:
    from wayplan.render.canvas import Canvas


@dataclass(frozen=True, slots=True)
class TrajectoryLayer:
    """``poses`` (k, 3) [x, y, yaw]; the body is a disc of ``radius`` m (drawn at
    least a few pixels wide, so it shows on a large map)."""

    poses: np.ndarray
    radius: float = 0.0
    colour: RGB = palette.TRAJECTORY_RGB
    body: RGB = palette.ROBOT_RGB

    def draw(self, canvas: Canvas) -> None:
        poses = np.asarray(self.poses, dtype=np.float64).reshape(-1, 3)
        if len(poses) == 0:
            return
        draw = canvas.draw
        if len(poses) >= 2:
            points = canvas.world_to_pixels(poses[:, :2]).ravel().tolist()
            width = max(2, PathLayer(poses[:, :2]).line_width(canvas) - 1)
            draw.line(points, fill=self.colour, width=width)
        x, y, yaw = poses[-1]
        pixels_per_metre = canvas.pixels_per_cell / canvas.grid.resolution
        reach = max(self.radius, 3.0 / pixels_per_metre)  # never under 3 pixels
        tip = (x + math.cos(yaw) * reach, y + math.sin(yaw) * reach)
        (cx, cy), (tx, ty) = canvas.world_to_pixels(np.array([[x, y], tip])).tolist()
        r = reach * pixels_per_metre
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), outline=self.body, width=2)
        draw.line((cx, cy, tx, ty), fill=self.body, width=2)
