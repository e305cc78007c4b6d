"""Velocity limits of a differential-drive robot and the command they allow.

Shared by the online avoiders (a command must stay within the robot's limits) and
the simulated robot (``wayplan_sim.unicycle``), so both limit a command the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wayplan.kernels.follow import limit_velocity


@dataclass(frozen=True, slots=True)
class Limits:
    max_linear_speed: float  # m/s
    max_angular_speed: float  # rad/s
    max_linear_accel: float  # m/s²
    max_angular_accel: float  # rad/s²
    min_linear_speed: float | None = None  # m/s, None: -max_linear_speed (full reverse)

    def __post_init__(self) -> None:
        for name in (
            "max_linear_speed",
            "max_angular_speed",
            "max_linear_accel",
            "max_angular_accel",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value}")
        low = self.reverse_limit
        if not (math.isfinite(low) and low <= 0):
            raise ValueError(f"min_linear_speed must be finite and <= 0, got {low}")

    @property
    def reverse_limit(self) -> float:
        return -self.max_linear_speed if self.min_linear_speed is None else self.min_linear_speed


@dataclass(frozen=True, slots=True)
class Twist:
    linear: float = 0.0  # v, m/s along the robot's x axis
    angular: float = 0.0  # ω, rad/s counter-clockwise


def limit_command(command: Twist, current: Twist, limits: Limits, dt: float) -> Twist:
    """The velocity the robot reaches from ``current`` when it is commanded ``command``
    for ``dt``: within the speed limits, and changed by at most accel × dt (the rule of
    ``kernels.follow.limit_velocity``, which the path follower's rollout applies too)."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt}")
    if not (math.isfinite(command.linear) and math.isfinite(command.angular)):
        raise ValueError("command must be finite")
    v, w = limit_velocity(
        float(command.linear),
        float(command.angular),
        float(current.linear),
        float(current.angular),
        limits.reverse_limit,
        limits.max_linear_speed,
        limits.max_angular_speed,
        limits.max_linear_accel,
        limits.max_angular_accel,
        float(dt),
    )
    return Twist(v, w)
