"""What every avoider gets and gives for one control step.

An avoider is a pure function of its input and the memory it left in the previous
step's state. It returns the command it wants; the engine keeps the command within
the robot's limits, signs the state and builds the reply, so no avoider can break
those rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wayplan.errors import StepStatus
from wayplan.kinematics import Limits


@dataclass(frozen=True, slots=True)
class Scan:
    """A LaserScan in the robot frame. ``ranges`` holds ``inf`` for every beam with no
    return, so range discontinuities (Tangent Bug) and free directions stay visible."""

    angles: np.ndarray  # (n,) radians, robot frame
    ranges: np.ndarray  # (n,) metres, inf = no return
    range_max: float

    @classmethod
    def empty(cls) -> Scan:
        return cls(np.zeros(0), np.zeros(0), math.inf)

    @property
    def hits(self) -> np.ndarray:
        """Obstacle returns as (k, 2) robot-frame points."""
        ok = np.isfinite(self.ranges)
        r, a = self.ranges[ok], self.angles[ok]
        return np.column_stack([r * np.cos(a), r * np.sin(a)])


@dataclass(frozen=True, slots=True)
class StepInput:
    x: float
    y: float
    yaw: float
    goal_x: float
    goal_y: float
    goal_yaw: float | None
    scan: Scan
    radius: float
    limits: Limits
    linear: float  # current velocity
    angular: float
    dt: float
    path: np.ndarray | None = None  # (n, 3) [x, y, yaw] to follow, when the request has one
    min_linear_speed: float = 0.0  # m/s, the follower's forward floor while driving

    def goal_in_robot_frame(self) -> tuple[float, float]:
        dx, dy = self.goal_x - self.x, self.goal_y - self.y
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * dx + s * dy, -s * dx + c * dy

    @property
    def distance_to_goal(self) -> float:
        return math.hypot(self.goal_x - self.x, self.goal_y - self.y)


@dataclass(slots=True)
class StepOutput:
    status: StepStatus
    linear: float  # wanted; the engine limits it
    angular: float
    mode: str
    state: dict[str, Any]
    events: list[str] = field(default_factory=list)
    message: str = ""
